"""The Khronos glTF-Validator test suite (../shared/assets/gltf-validator) through prepass' glTF loader.

Every case file either loads or raises GltfError -- never another exception, never a hang (10 s
alarm per case). The expected outcome comes from the validator's own report next to each file:

* no errors in the report -> the file must load;
* errors, every one of them on the allow-list below (harmless to us) -> the file must load;
* otherwise -> GltfError, and its ``json_path`` must be (a prefix of, or inside) the JSON pointer of
  one of the report's errors that is not allow-listed.
"""

from __future__ import annotations

import json
import re
import signal
import sys
from pathlib import Path

import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.assets.gltf import SUPPORTED_EXTENSIONS, load_gltf
from prepass.errors import GltfError

SUITE = Path(__file__).resolve().parents[3] / "shared" / "assets" / "gltf-validator"
TIMEOUT_S = 10

#: report error codes the loader tolerates (loading with a warning), and why that is harmless
ALLOWED_CODES = {
    # an extension object on an object it does not belong to: we never read it there
    "UNEXPECTED_EXTENSION_OBJECT": "misplaced extension objects are never read",
    # declared accessor min/max disagree with the data: bounds are computed from the decoded data
    "ACCESSOR_MIN_MISMATCH": "bounds come from the data, not from accessor.min",
    "ACCESSOR_MAX_MISMATCH": "bounds come from the data, not from accessor.max",
    "ACCESSOR_ELEMENT_OUT_OF_MIN_BOUND": "bounds come from the data, not from accessor.min",
    "ACCESSOR_ELEMENT_OUT_OF_MAX_BOUND": "bounds come from the data, not from accessor.max",
    # data-quality issues repaired deterministically (with a warning)
    "ACCESSOR_NON_CLAMPED": "COLOR_0 is clamped to [0, 1]",
    "ACCESSOR_VECTOR3_NON_UNIT": "normals and tangents are renormalised",
    "ACCESSOR_INVALID_SIGN": "tangent w is replaced by its sign",
    "ROTATION_NON_UNIT": "node quaternions are normalised (a zero one is an error)",
    "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION": "rotation keyframes are normalised",
    # layout rules that matter to a GPU binding the file's buffers directly; we decode on the CPU
    "MESH_PRIMITIVE_ACCESSOR_WITHOUT_BYTESTRIDE": "tightly packed is unambiguous on the CPU (Khronos' Box "
                                                  "sample shares a view this way)",
    "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE": "a byteStride equal to the element size is tightly packed "
                                                  "(Khronos' Fox sample has it); any other stride is an error",
    # extension-specific requirements of extensions we do not implement
    "MESH_PRIMITIVE_NO_TANGENT_SPACE": "tangents are always generated when absent",
    "NON_REQUIRED_EXTENSION": "KHR_mesh_quantization is supported, required or not",
    # unreadable images become the documented 1x1 fallback texture (a warning)
    "IMAGE_DATA_INVALID": "undecodable image -> fallback texture",
    "IMAGE_UNEXPECTED_EOS": "truncated image -> fallback texture",
}
#: codes allowed only under /images/ (a missing or unfetchable image -> fallback texture)
IMAGE_FALLBACK_CODES = {"IO_ERROR", "INVALID_URI"}
#: single files with a reason
ALLOWED_FILES = {
    "ext/KHR_texture_transform/data/textureInfo/uv_sets.gltf":
        "only the (ignored, unsupported) KHR_texture_transform texCoord override names the missing UV set",
}


def _ignored_extension(pointer: str, code: str = "") -> bool:
    """The error lies inside an extension object that the loader does not implement (never read).

    The extension object itself must still be a declared JSON object (TYPE_MISMATCH and
    UNDECLARED_EXTENSION at the extension's own pointer are structural errors)."""
    m = re.search(r"/extensions/([^/]+)(/|$)", pointer)
    if m is None or m.group(1) in SUPPORTED_EXTENSIONS:
        return False
    return not (m.group(2) == "" and code in ("TYPE_MISMATCH", "UNDECLARED_EXTENSION"))


def _allowed(msg: dict) -> bool:
    code, ptr = msg["code"], msg.get("pointer", "")
    if code in ALLOWED_CODES or _ignored_extension(ptr, code):
        return True
    return code in IMAGE_FALLBACK_CODES and ptr.startswith("/images/")


def _cases():
    if not SUITE.is_dir():
        return []
    return sorted(p for p in SUITE.rglob("*") if p.suffix in (".gltf", ".glb") and p.is_file())


CASES = _cases() or [None]  # None: the suite is absent -> one test that skips with the reason


def _id(p: Path | None) -> str:
    return "suite-absent" if p is None else str(p.relative_to(SUITE))


def _matches(path: str, pointer: str) -> bool:
    if pointer in ("", "/"):
        return True
    return path == pointer or path.startswith(pointer + "/") or pointer.startswith(path + "/")


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def test_suite_present(shared_assets):
    if not SUITE.is_dir():
        pytest.skip(f"{SUITE} is absent")
    assert len(CASES) == 372


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_validator_case(shared_assets, case):
    if case is None:
        pytest.skip(f"{SUITE} is absent (the glTF-Validator test data lives in ../shared)")
    report = json.loads(Path(str(case) + ".report.json").read_text())
    errors = [m for m in report["issues"]["messages"] if m["severity"] == 0]
    rel = _id(case)
    blocking = [m for m in errors if not _allowed(m)]
    must_load = not blocking or rel in ALLOWED_FILES
    timer = hasattr(signal, "setitimer")  # POSIX; elsewhere the case runs without the alarm
    if timer:
        old = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, TIMEOUT_S)
    try:
        asset = load_gltf(case)
        outcome, exc = "loaded", None
    except GltfError as e:
        outcome, exc = "GltfError", e
    except _Hang:
        pytest.fail(f"{rel}: no result after {TIMEOUT_S} s")
    finally:
        if timer:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    # (any other exception type propagates and fails the test)
    summary = [f"{m['code']}@{m.get('pointer', '')}" for m in errors]
    if must_load:
        assert outcome == "loaded", f"{rel} should load (report errors {summary} are allow-listed): {exc}"
        if errors:  # a tolerated problem is never silent
            assert asset.warnings, f"{rel}: loaded despite {summary} without a warning"
    else:
        assert outcome == "GltfError", f"{rel} loaded despite {summary}"
        assert isinstance(exc.json_path, str)
        pointers = [m.get("pointer", "") for m in blocking]
        assert any(_matches(exc.json_path, p) for p in pointers), (
            f"{rel}: json_path {exc.json_path!r} is not among the report's pointers {pointers}: {exc}")
        assert exc.json_path in str(exc) or exc.json_path == ""
        assert "internal error" not in str(exc), str(exc)  # a check caught it, not the safety net
