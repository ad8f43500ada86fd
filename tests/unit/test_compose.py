"""WGSL composition (prepass.shaders.compose): includes pasted once, cycles and missing files named
by file:line, defines as validated consts, a line map that points every composed line back at its
real file and line, compile errors reported at the broken file's line, and every shader (every
variant of VARIANTS) compiling."""

from __future__ import annotations

import re
import sys
import textwrap
from pathlib import Path

import pytest

try:
    import prepass  # noqa: F401
except ImportError:  # not installed: run from the checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from prepass.errors import ShaderError
from prepass.shaders.compose import SHADER_ROOT, VARIANTS, compose, list_shaders, shader_module, variants

_FN = re.compile(r"^\s*fn\s+(\w+)\s*\(", re.M)


def write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text).lstrip("\n"))
    return root


def line_of(text: str, needle: str) -> int:
    """1-based number of the first line of ``text`` containing ``needle``."""
    for i, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return i
    raise AssertionError(f"{needle!r} not in text")


def all_variants():
    return [pytest.param(name, d, id=name + ("[" + ",".join(f"{k}={v}" for k, v in sorted(d.items())) + "]" if d else ""))
            for name in list_shaders() for d in variants(name)]


# -- includes -----------------------------------------------------------------------
def test_include_pasted_once_through_two_paths(tmp_path):
    write(tmp_path, {
        "lib/common.wgsl": "fn common_fn() -> f32 { return 1.0; }\n",
        "lib/a.wgsl": '#include "lib/common.wgsl"\nfn a_fn() -> f32 { return common_fn(); }\n',
        "lib/b.wgsl": '#include "lib/common.wgsl"\nfn b_fn() -> f32 { return common_fn() * 2.0; }\n',
        "top.wgsl": '#include "lib/a.wgsl"\n#include "lib/b.wgsl"\n#include "lib/common.wgsl"\nfn top() {}\n',
    })
    c = compose("top.wgsl", root=tmp_path)
    assert c.files == ("top.wgsl", "lib/a.wgsl", "lib/common.wgsl", "lib/b.wgsl")
    assert c.code.count("fn common_fn") == 1
    assert _FN.findall(c.code) == ["common_fn", "a_fn", "b_fn", "top"]  # dependencies first
    # the dropped second/third includes still keep their (blank) line in the map
    for rel, i in [("lib/b.wgsl", 1), ("top.wgsl", 3)]:
        k = c.line_map.index((rel, i))
        assert c.code.splitlines()[k] == ""


def test_an_include_spelled_two_ways_is_one_file_and_may_carry_a_comment(tmp_path):
    """Includes are de-duplicated by the file they name, not the spelling (before: "lib/p.wgsl"
    then "./lib/p.wgsl" pasted it twice — a redefinition), and an include line may end in a
    comment (before: the #include stayed in the WGSL)."""
    write(tmp_path, {
        "lib/p.wgsl": "fn p_fn() -> f32 { return 1.0; }\n",
        "top.wgsl": '#include "lib/p.wgsl"  // the helper\n#include "./lib/p.wgsl"\n#include "lib/../lib/p.wgsl"\n'
                    "fn top() {}\n",
    })
    c = compose("top.wgsl", root=tmp_path)
    assert c.code.count("fn p_fn") == 1 and "#include" not in c.code
    assert c.files == ("top.wgsl", "lib/p.wgsl")


def test_define_types_are_part_of_the_cache_key_and_numpy_values_are_taken(gpu):
    """True, 1 and 1.0 are equal in Python but not in WGSL (true, 1i, 1.0f): a module built with
    one is not handed out for another (before: X = 1 got X = 1.0's module back); numpy integers and
    bools are defines like Python's."""
    import numpy as np

    src = "fn f() { let y = X; }\n"  # valid for any of the three
    modules = [shader_module(gpu, "t_key.wgsl", {"X": v}, source=src) for v in (1.0, 1, True)]
    assert len({id(m) for m in modules}) == 3  # three modules: const X = 1.0f / 1i / true
    code = compose("t.wgsl", {"A": np.int64(3), "B": np.bool_(True)}, source="fn g() {}\n").code
    assert "const A = 3i;" in code and "const B = true;" in code


def test_real_lib_included_twice_appears_once(gpu):
    # lib/lighting.wgsl includes lib/color.wgsl itself; naming color again must not paste it twice
    src = '#include "lib/lighting.wgsl"\n#include "lib/color.wgsl"\n#include "lib/lighting.wgsl"\n'
    c = compose("<twice>", source=src)
    assert c.files == ("<twice>", "lib/lighting.wgsl", "lib/color.wgsl")
    names = _FN.findall(c.code)
    assert len(names) == len(set(names)) and "luminance" in names
    shader_module(gpu, "<twice>", source=src)  # a duplicate fn would not compile


@pytest.mark.parametrize("name", list_shaders())
def test_real_shaders_paste_each_file_once(name):
    c = compose(name, variants(name)[0])
    assert len(c.files) == len(set(c.files)), c.files
    names = _FN.findall(c.code)
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
    assert "#include" not in c.code


def test_include_cycle_names_file_and_line(tmp_path):
    write(tmp_path, {
        "a.wgsl": '// a\n#include "b.wgsl"\nfn a() {}\n',
        "b.wgsl": '// b\n\n#include "a.wgsl"\nfn b() {}\n',
        "self.wgsl": 'fn s() {}\n#include "self.wgsl"\n',
    })
    with pytest.raises(ShaderError) as exc:
        compose("a.wgsl", root=tmp_path)
    assert str(exc.value).startswith("b.wgsl:3: include cycle"), str(exc.value)
    assert (exc.value.file, exc.value.line) == ("b.wgsl", 3)
    with pytest.raises(ShaderError, match=r"^self\.wgsl:2: include cycle"):
        compose("self.wgsl", root=tmp_path)


def test_missing_include_names_file_and_line(tmp_path):
    write(tmp_path, {"outside.wgsl": "fn x() {}\n"})  # exists, but is not under the shader root
    root = write(tmp_path / "root", {
        "top.wgsl": '#include "lib/ok.wgsl"\n\n#include "lib/missing.wgsl"\n',
        "lib/ok.wgsl": '// fine\n#include "lib/gone.wgsl"\n',
        "escape.wgsl": '#include "../outside.wgsl"\n',
    })
    with pytest.raises(ShaderError) as exc:
        compose("top.wgsl", root=root)
    assert str(exc.value).startswith("lib/ok.wgsl:2: included file 'lib/gone.wgsl' not found"), str(exc.value)
    assert (exc.value.file, exc.value.line) == ("lib/ok.wgsl", 2)
    (root / "lib/ok.wgsl").write_text("// fine\n")
    with pytest.raises(ShaderError, match=r"^top\.wgsl:3: included file 'lib/missing\.wgsl' not found"):
        compose("top.wgsl", root=root)
    with pytest.raises(ShaderError, match=r"^escape\.wgsl:1: included file '\.\./outside\.wgsl' not found"):
        compose("escape.wgsl", root=root)  # includes cannot leave the shader root
    with pytest.raises(ShaderError, match="not found"):
        compose("nope.wgsl", root=root)
    with pytest.raises(ShaderError, match=r"^<src>:1: included file"):
        compose("<src>", source='#include "lib/nope.wgsl"\n')


# -- defines ------------------------------------------------------------------------
def test_defines_become_sorted_consts():
    c = compose("<d>", {"SPOT": True, "OFF": False, "COUNT": 3, "NEG": -7, "SCALE": 0.25, "TINY": 1e-5},
                source="fn f() {}\n")
    lines = c.code.splitlines()
    assert lines[:6] == [
        "const COUNT = 3i;", "const NEG = -7i;", "const OFF = false;",
        "const SCALE = 0.25f;", "const SPOT = true;", "const TINY = 1.000000000e-05f;",
    ]
    assert c.line_map[:6] == tuple(("<defines>", i) for i in range(1, 7))
    assert lines[6] == "fn f() {}" and c.locate(7) == ("<d>", 1)
    assert compose("<d>", {}, source="x\n").code == compose("<d>", None, source="x\n").code == "x\n"


@pytest.mark.parametrize("name", ["spot", "Spot", "1A", "A-B", "A B", "", "É"])
def test_define_names_are_validated(name):
    with pytest.raises(ShaderError, match="UPPER_CASE"):
        compose("<d>", {name: 1}, source="")


@pytest.mark.parametrize("value", ["1", None, [1], (1,), 1j, float("inf"), float("-inf"), float("nan"), 1e39,
                                   2**31, -(2**31), 2**40])
def test_define_values_are_validated(value):
    with pytest.raises(ShaderError, match="define values"):
        compose("<d>", {"X": value}, source="")


def test_defines_compile_with_their_types(gpu):
    import numpy as np

    defines = {"B": True, "I": -(2**31) + 1, "J": 2**31 - 1, "F": 0.1, "G": 1e-30, "H": 3e38,
               "K": np.float64(0.5), "L": -0.0}
    src = ("const B2: bool = B;\nconst I2: i32 = I;\nconst J2: i32 = J;\nconst F2: f32 = F;\n"
           "const G2: f32 = G;\nconst H2: f32 = H;\nconst K2: f32 = K;\nconst L2: f32 = L;\n")
    assert "const K = 0.5f;" in compose("<typed>", defines, source=src).code
    shader_module(gpu, "<typed>", defines, source=src)


# -- the line map -----------------------------------------------------------------------
@pytest.mark.parametrize("name, defines", all_variants())
def test_line_map_points_at_the_real_lines(name, defines):
    c = compose(name, defines)
    lines = c.code.splitlines()
    assert len(lines) == len(c.line_map)
    real = {f: (SHADER_ROOT / f).read_text().splitlines() for f in c.files}
    seen = {f: [] for f in c.files}
    for k, (f, i) in enumerate(c.line_map):
        if f == "<defines>":
            assert lines[k].startswith("const ") and k < len(defines)
            continue
        original = real[f][i - 1]
        if original.lstrip().startswith("#include"):
            assert lines[k] == "", (f, i)
        else:
            assert lines[k] == original, (k + 1, f, i)
        assert c.locate(k + 1) == (f, i)
        seen[f].append(i)
    # every line of every file went in exactly once, in order
    for f, got in seen.items():
        assert got == list(range(1, len(real[f]) + 1)), f
    assert c.locate(0) == (name, 0) and c.locate(len(lines) + 5) == (name, len(lines) + 5)


# -- compile errors at file:line ------------------------------------------------------------
BROKEN_LIB = """
// lib/broken.wgsl — a library with a mistake
fn fine(x: f32) -> f32 {
    return x * 2.0;
}

fn broken(x: f32) -> f32 {
    let y = x +;
    return y;
}
"""

# (argument-type errors: naga's return-type errors also log an ERROR on the wgpu logger)
WRONG_TYPE_LIB = """
// lib/wrong.wgsl — parses, but does not validate
fn takes_f32(x: f32) -> f32 {
    return x;
}

fn wrong(x: f32) -> f32 {
    let a = x * 2.0;
    return takes_f32(vec2f(a));
}
"""


@pytest.fixture
def broken_root(tmp_path):
    return write(tmp_path, {
        "lib/broken.wgsl": BROKEN_LIB,
        "lib/wrong.wgsl": WRONG_TYPE_LIB,
        "lib/ok.wgsl": "fn ok() -> f32 { return 1.0; }\nfn twice(x: f32) -> f32 { return 2.0 * x; }\n",
        "top_parse.wgsl": '#include "lib/ok.wgsl"\n\nfn main_fn() -> f32 {\n    return ok() + ;\n}\n',
        "top_validate.wgsl": ('#include "lib/ok.wgsl"\n\nfn main_fn() -> f32 {\n    let v = ok();\n'
                              '    return twice(vec3f(v));\n}\n'),
        "uses_broken.wgsl": '#include "lib/ok.wgsl"\n#include "lib/broken.wgsl"\n\nfn main_fn() -> f32 {\n'
                            "    return broken(1.0);\n}\n",
        "uses_wrong.wgsl": '// top\n#include "lib/ok.wgsl"\n#include "lib/wrong.wgsl"\nfn main_fn() -> f32 {\n'
                           "    return wrong(1.0);\n}\n",
    })


def _error(gpu, name, root, defines=None) -> ShaderError:
    with pytest.raises(ShaderError) as exc:
        shader_module(gpu, name, defines, root=root)
    return exc.value


@pytest.mark.parametrize("defines", [None, {"A": 1, "B": 2.0}])  # defines shift the composed lines
def test_parse_error_in_top_file(gpu, broken_root, defines):
    e = _error(gpu, "top_parse.wgsl", broken_root, defines)
    assert str(e).startswith("top_parse.wgsl:4:19: "), str(e)
    assert (e.file, e.line) == ("top_parse.wgsl", 4)
    assert "expected expression" in str(e).splitlines()[0]


@pytest.mark.parametrize("defines", [None, {"A": 1}])
def test_parse_error_in_included_lib_file(gpu, broken_root, defines):
    e = _error(gpu, "uses_broken.wgsl", broken_root, defines)
    line = line_of(BROKEN_LIB.lstrip("\n"), "x +;")
    assert str(e).startswith(f"lib/broken.wgsl:{line}:16: "), str(e)
    assert (e.file, e.line) == ("lib/broken.wgsl", line)
    assert "wgsl:" + str(line) in str(e)  # the detail's positions are rewritten too


def test_validation_error_in_top_file(gpu, broken_root):
    # naga puts a validation error at the start of the function; the report underlines the
    # offending expression, and that is the line reported
    e = _error(gpu, "top_validate.wgsl", broken_root)
    assert str(e).startswith("top_validate.wgsl:5:12: "), str(e)
    assert "validation error" in str(e).splitlines()[0].lower()


def test_validation_error_in_included_lib_file(gpu, broken_root):
    e = _error(gpu, "uses_wrong.wgsl", broken_root)
    line = line_of(WRONG_TYPE_LIB.lstrip("\n"), "return takes_f32(vec2f(a))")
    assert str(e).startswith(f"lib/wrong.wgsl:{line}:12: "), str(e)
    assert (e.file, e.line) == ("lib/wrong.wgsl", line)


def test_error_in_source_with_a_label_that_is_not_a_file_name(gpu):
    # the harness names its modules "<harness:…>"; positions must map for any label
    src = '#include "lib/color.wgsl"\nfn f() -> f32 {\n    return luminance(vec2f(1.0));\n}\n'
    with pytest.raises(ShaderError) as exc:
        shader_module(gpu, "<harness:lib/color.wgsl>", source=src)
    assert str(exc.value).startswith("<harness:lib/color.wgsl>:3:12: "), str(exc.value)
    with pytest.raises(ShaderError, match=r"^<label>:2:18: .*expected expression"):
        shader_module(gpu, "<label>", source="fn f() -> f32 {\n    return 1.0 + ;\n}\n")


def test_shader_without_its_defines_names_the_line(gpu, tmp_path):
    # a variant shader compiled without the define it branches on: naga's "no definition in
    # scope" must point at the line using the missing const, through the includes before it
    # (no shipped shader needs defines any more, so the shader is written here)
    root = write(tmp_path, {
        "lib/shade.wgsl": """
            fn shade(x: f32) -> f32 {
                return x * 0.5;
            }
            """,
        "passes/variant.wgsl": """
            // passes/variant.wgsl — SPOT selects the spot model
            #include "lib/shade.wgsl"

            @fragment
            fn fs_main(@builtin(position) p: vec4f) -> @location(0) vec4f {
                var v = shade(p.x);
                if (SPOT) {
                    v = v * 2.0;
                }
                return vec4f(v);
            }
            """,
    })
    name = "passes/variant.wgsl"
    with pytest.raises(ShaderError) as exc:
        shader_module(gpu, name, root=root)
    line = line_of((root / name).read_text(), "if (SPOT)")
    assert str(exc.value).startswith(f"{name}:{line}:"), str(exc.value)
    assert (exc.value.file, exc.value.line) == (name, line)
    assert "SPOT" in str(exc.value).splitlines()[0]
    for spot in (False, True):  # with its define it compiles, both ways
        assert shader_module(gpu, name, {"SPOT": spot}, root=root) is not None


def test_shader_module_is_cached_per_root(gpu, tmp_path):
    a = write(tmp_path / "a", {"s.wgsl": "fn f() -> f32 { return 1.0; }\n"})
    b = write(tmp_path / "b", {"s.wgsl": "fn f() -> f32 { return 2.0; }\n"})
    ma = shader_module(gpu, "s.wgsl", root=a)
    assert shader_module(gpu, "s.wgsl", root=a) is ma
    assert shader_module(gpu, "s.wgsl", root=b) is not ma
    assert shader_module(gpu, "lib/color.wgsl") is shader_module(gpu, "lib/color.wgsl", root=SHADER_ROOT)


# -- the shader list and its variants ---------------------------------------------------------
def test_list_shaders_lists_every_wgsl_file():
    on_disk = sorted(p.relative_to(SHADER_ROOT).as_posix() for p in SHADER_ROOT.rglob("*.wgsl"))
    listed = list_shaders()
    # every file but the include-only ones, which their listed includers compile (compose.INCLUDE_ONLY)
    from prepass.shaders.compose import INCLUDE_ONLY

    assert sorted(listed) == [f for f in on_disk if f not in INCLUDE_ONLY]
    for inc, users in INCLUDE_ONLY.items():
        assert inc in on_disk and set(users) <= set(listed) | set(INCLUDE_ONLY)
        assert all(inc in compose(u, variants(u)[0]).files for u in users)
    assert len(listed) == len(set(listed))
    assert {"lib/view.wgsl", "lib/normals.wgsl", "lib/color.wgsl", "lib/lighting.wgsl",
            "lib/fullscreen.wgsl", "lib/instance.wgsl", "lib/lights.wgsl", "lib/material.wgsl",
            "passes/light_common.wgsl", "passes/light_accumulation.wgsl", "passes/deferred_shade.wgsl",
            "materials/standard.wgsl"} <= set(listed)


def test_list_shaders_under_another_root(tmp_path):
    write(tmp_path, {"lib/z.wgsl": "", "lib/a.wgsl": "", "passes/p.wgsl": "", "other/x.wgsl": "", "lib/n.txt": ""})
    assert list_shaders(tmp_path) == ["lib/a.wgsl", "lib/z.wgsl", "passes/p.wgsl"]


def test_variants_table(monkeypatch):
    listed = set(list_shaders())
    assert isinstance(VARIANTS, dict)
    assert set(VARIANTS) <= listed, set(VARIANTS) - listed
    for name, sets in VARIANTS.items():
        assert isinstance(sets, list) and sets and all(isinstance(d, dict) for d in sets), name
        assert len({tuple(sorted(d.items())) for d in sets}) == len(sets), f"{name}: duplicate variants"
    # a shader not in the table is built once, without defines
    for name in listed - set(VARIANTS):
        assert variants(name) == [{}], name
    assert variants("passes/not_a_shader.wgsl") == [{}]
    variants("lib/color.wgsl")[0]["X"] = 1  # the default is a fresh list every time
    assert variants("lib/color.wgsl") == [{}]
    # a listed shader gets copies of its entries: changing them does not change the table
    monkeypatch.setitem(VARIANTS, "passes/geometry.wgsl", [{"SPOT": False}, {"SPOT": True}])
    got = variants("passes/geometry.wgsl")
    assert got == [{"SPOT": False}, {"SPOT": True}]
    assert got is not VARIANTS["passes/geometry.wgsl"] and got[0] is not VARIANTS["passes/geometry.wgsl"][0]
    got[0]["SPOT"] = 1
    got.append({"EXTRA": True})
    assert VARIANTS["passes/geometry.wgsl"] == [{"SPOT": False}, {"SPOT": True}]


@pytest.mark.parametrize("name, defines", all_variants())
def test_every_shader_variant_compiles(gpu, name, defines):
    from prepass.shaders.compose import FEATURES

    if FEATURES.get(name, "") not in gpu.features | {""}:  # as `prepass shaders` skips it
        pytest.skip(f"{name} needs the device feature {FEATURES[name]!r}, which this device lacks")
    assert shader_module(gpu, name, defines or None) is not None
