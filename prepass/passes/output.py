"""OutputPass: the end of every renderer's frame — the PostFX chain's tone-mapping pass
(``prepass.passes.postfx.tonemap.ToneMapPass``, frame pass ``"tonemap"``), which writes
``output.color``. The name stays for the foundation's API and tests."""

from .postfx.tonemap import OutputPass, ToneMapOptions, ToneMapPass

__all__ = ["OutputPass", "ToneMapOptions", "ToneMapPass"]
