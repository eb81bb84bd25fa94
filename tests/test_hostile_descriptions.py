"""Hostile description files: they never run code, hang or exhaust memory (issue 11, item 1).

Users share description files the way they share URDFs, so a description is
untrusted input.  The catalogue below tries what a hostile (or careless) one
would: code in every free-text field and in the file path, str.format
templates, huge powers and literals, deep nesting, huge and non-UTF-8 files,
names that are keywords, builtins, macros or the generated code's own names,
path traversal in ``name``.  Names, templates and expressions are checked
when the description is parsed, so most cases are tested there (each must
raise DescriptionError naming the key, quickly); free text must reach the
generated code only as escaped, inert literals, tested on the emitters
directly (the module text is compiled and run, the C checked by gcc) and by
deriving one hostile description end to end in a temporary cache, where a
canary file must not appear and nothing outside the cache may be written.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from parakin.mechanisms import (
    DescriptionError,
    load,
    load_description,
    parse_description,
)
from parakin.mechanisms import resource_limits as limits


def _data(name="rps3"):
    return tomllib.loads(load(name).text)


def _files(root: Path, skip: Path | None = None) -> set:
    return {p for p in root.rglob("*") if skip is None or skip not in p.parents and p != skip}


# --- parse stage: names, templates, expressions, limits ------------------------------------
def _set_param(name):
    def edit(d):
        d["parameters"][1]["name"] = name
    return edit


def _set_coord(name):
    def edit(d):
        d["pose"]["coordinates"][2]["name"] = name
    return edit


def _set_let(name):
    def edit(d):
        d["limbs"][0]["let"][name] = "[0, 0, 1]"
    return edit


def _set_expr(value):
    def edit(d):
        d["limbs"][0]["let"]["s2"] = value
    return edit


def _set_limb_name(template):
    def edit(d):
        d["limbs"][0]["name"] = template
    return edit


DEEP = "sqrt(" * 40 + "b" + ")" * 40  # below Python's own 200-parenthesis limit, above ours (32)

HOSTILE = [
    # mechanism name: file names, a module name, the C symbol prefix
    ("name traversal", lambda d: d.update(name="../../x"), r"\.name: name '\.\./\.\./x' must be lower-case"),
    ("name trailing newline", lambda d: d.update(name="rps3\n"), r"must be lower-case"),
    ("name keyword", lambda d: d.update(name="import"), r"\.name: 'import' is not a usable name: a Python keyword"),
    ("name builtin", lambda d: d.update(name="list"), r"'list' is not a usable name: a Python keyword or builtin"),
    ("name C keyword", lambda d: d.update(name="double"), r"'double' is not a usable name: a C keyword"),
    ("name generated", lambda d: d.update(name="np"), r"'np' is not a usable name: used by the generated code"),
    ("name too long", lambda d: d.update(name="x" * 65), r"at most 64"),
    # names that become identifiers of the generated code
    ("parameter keyword", _set_param("lambda"), r"parameters\[1\]: 'lambda' is not a usable name: a Python keyword"),
    ("parameter soft keyword", _set_param("match"), r"'match' is not a usable name: a Python keyword"),
    ("parameter builtin", _set_param("print"), r"'print' is not a usable name: a Python keyword or builtin"),
    ("parameter dunder builtin", _set_param("__import__"), r"'__import__' is not a usable name"),
    ("parameter C keyword", _set_param("int"), r"'int' is not a usable name"),
    ("parameter C keyword 2", _set_param("restrict"), r"'restrict' is not a usable name: a C keyword"),
    ("parameter math macro", _set_param("NAN"), r"'NAN' is not a usable name: a C keyword or <math.h> macro"),
    ("parameter M_PI", _set_param("M_PI"), r"'M_PI' is not a usable name: a C keyword or <math.h> macro"),
    ("parameter gnu macro", _set_param("linux"), r"'linux' is not a usable name: a C keyword or <math.h> macro"),
    ("parameter C reserved", _set_param("_Zx"), r"'_Zx' is not a usable name: reserved in C"),
    ("parameter np", _set_param("np"), r"'np' is not a usable name: used by the generated code"),
    ("parameter loop index", _set_param("i"), r"'i' is not a usable name: used by the generated code"),
    ("parameter batch size", _set_param("n"), r"'n' is not a usable name: used by the generated code"),
    ("parameter port", _set_param("geometry"), r"'geometry' is not a usable name: used by the generated code"),
    ("parameter out_", _set_param("out_q"), r"'out_q' is not a usable name: used by the generated code"),
    ("parameter newline", _set_param("a\nimport os"), r"is not a usable name: not an ASCII identifier"),
    ("parameter trailing newline", _set_param("a\n"), r"is not a usable name: not an ASCII identifier"),
    ("parameter non-ASCII", _set_param("\u00e4"), r"is not a usable name: not an ASCII identifier"),
    ("parameter rate clash", _set_param("psi_dot"), r"psi_dot: a name that the generated code gives to a rate"),
    ("parameter actuator rate clash", _set_param("q1_ddot"), r"q1_ddot: a name that the generated code gives"),
    ("coordinate keyword", _set_coord("while"), r"coordinates\[2\]\.name: 'while' is not a usable name"),
    ("coordinate builtin", _set_coord("exec"), r"'exec' is not a usable name: a Python keyword or builtin"),
    ("coordinate generated", _set_coord("batch"), r"'batch' is not a usable name: used by the generated code"),
    ("constrained keyword", lambda d: d["pose"].update(constrained=["for", "x", "y"]), r"constrained: 'for' is not"),
    ("let keyword", _set_let("def"), r"let: 'def' is not a usable name: a Python keyword"),
    ("let builtin", _set_let("sum"), r"let: 'sum' is not a usable name: a Python keyword or builtin"),
    ("foreach keyword", lambda d: d["limbs"][0]["foreach"].update({"if": [1, 2, 3]}), r"foreach: 'if' is not"),
    # limb name templates: plain substitution of the foreach values, never str.format
    ("template attribute", _set_limb_name("{index.__class__.__mro__}"), r"\{index\.__class__\.__mro__\} is not a loop"),
    ("template huge pad", _set_limb_name("{index:>3000000000}"), r"\{index:>3000000000\} is not a loop variable"),
    ("template conversion", _set_limb_name("{i!r}"), r"\{i!r\} is not a loop variable"),
    ("template positional", _set_limb_name("{0}"), r"\{0\} is not a loop variable"),
    ("template item", _set_limb_name("{beta[0]}"), r"\{beta\[0\]\} is not a loop variable"),
    ("template stray brace", _set_limb_name("limb {i"), r"unmatched brace"),
    ("template too long", _set_limb_name("x" * 101), r"exceeds the limit of 100"),
    ("template not a string", _set_limb_name(["limb"]), r"expected a string"),
    # expressions: bounded work
    ("power tower", _set_expr("10**10**10"), r"let\.s2: exponent 1e\+10 in '10\*\*10\*\*10' exceeds the limit \|exponent\| <= 16"),
    ("big exponent", _set_expr("[b**100, 0, 0]"), r"exponent 100 .* exceeds the limit"),
    ("symbolic exponent", _set_expr("[b**b, 0, 0]"), r"the exponent 'b' .* must be a constant number"),
    ("huge literal", _set_expr("[" + "9" * 400 + ", 0, 0]"), r"constant of 400 digits .* exceeds the limit \|constant\| <= 1e\+15"),
    ("huge float", _set_expr("[1e300, 0, 0]"), r"constant 1e\+300 .* exceeds the limit"),
    ("integer growth", _set_expr("[" + "*".join(["1000"] * 8) + ", 0, 0]"), r"constant of 19 digits .* exceeds the limit \|constant\| <= 1e\+15"),
    ("deep nesting", _set_expr(DEEP), r"nested deeper than the limit of 32"),
    ("unary chain", _set_expr("-" * 900 + "b"), r"nested deeper than the limit of 32"),
    ("long expression", _set_expr("+".join(["b"] * 600)), r"expression of 1199 characters exceeds the limit of 1000"),
    # structure limits and malformed values
    ("too many foreach values", lambda d: d["limbs"][0]["foreach"].update(
        i=list(range(13)), beta=["0"] * 13), r"foreach: 13 values exceed the limit of 12"),
    ("too many limbs", lambda d: d["limbs"].extend([dict(d["limbs"][0])] * 4), r"limbs: 13 limbs exceed the limit of 12"),
    ("too many parameters", lambda d: d["parameters"].extend(
        {"name": f"p{k}", "default": 1.0} for k in range(40)), r"42 parameters exceed the limit of 32"),
    ("too many lets", lambda d: d["limbs"][0]["let"].update({f"v{k}": "1" for k in range(70)}), r"names exceed the limit of 64"),
    ("too many joints", lambda d: d["limbs"][0]["joints"].extend([{"type": "R", "axis": "s2", "point": "B"}] * 6),
     r"9 joints exceed the limit of 6"),
    ("huge title", lambda d: d.update(title="x" * 2000), r"title: text of 2000 characters exceeds the limit of 1000"),
    ("huge doc", lambda d: d["parameters"][0].update(doc="x" * 30000), r"doc: text of 30000 characters exceeds"),
    ("limb not a table", lambda d: d["limbs"].append(1), r"expected a table, got int"),
    ("parameters not a list", lambda d: d.update(parameters="a"), r"parameters: expected an array of tables"),
    ("joints not a list", lambda d: d["limbs"][0].update(joints={"type": "P"}), r"joints: expected an array of tables"),
    # body name templates are filled like limb names: no str.format fields or padding
    ("body name format attribute", lambda d: d["limbs"][0]["bodies"][0].update(name="rod {i.__class__}"),
     r"bodies\[0\]\.name: template .* is not a loop variable"),
    ("body name format padding", lambda d: d["limbs"][0]["bodies"][0].update(name="rod {i:>3000000000}"),
     r"bodies\[0\]\.name: template .* is not a loop variable"),
    ("too many bodies", lambda d: d["limbs"][0]["bodies"].extend([dict(d["limbs"][0]["bodies"][0])] * 6),
     r"bodies exceed the limit of 6 per limb"),
    ("workspace bound not a number", lambda d: d["workspace"].update(z=["a", 1]), r"malformed description|expected"),
]


@pytest.mark.parametrize("edit, match", [h[1:] for h in HOSTILE], ids=[h[0] for h in HOSTILE])
def test_hostile_description_is_refused_at_parsing(edit, match):
    data = _data()
    edit(data)
    with pytest.raises(DescriptionError, match=match):
        parse_description(data, "hostile.toml")


def test_builtins_pass_the_name_and_limit_checks():
    for name in ("prs3", "rps3", "tricept"):
        spec = load(name)
        assert len(spec.limbs) <= limits.MAX_LIMBS
    assert [lb.name for lb in load("tricept").limbs] == ["leg 1", "leg 2", "leg 3", "passive UP"]


def test_limb_name_template_substitutes_loop_values_only():
    data = _data()
    data["limbs"][0]["name"] = "leg {i} at {beta} ({index})"
    spec = parse_description(data, "t.toml")
    assert [lb.name for lb in spec.limbs] == ["leg 1 at 11*pi/6 (1)", "leg 2 at 7*pi/6 (2)", "leg 3 at pi/2 (3)"]


# --- the file itself ---------------------------------------------------------------------
def test_huge_file_is_refused_without_reading_it_all(tmp_path):
    path = tmp_path / "huge.toml"
    with open(path, "wb") as fh:
        fh.write(load("rps3").text.encode())
        fh.write(b"#" * (limits.MAX_FILE_BYTES + 10) + b"\n")
    with pytest.raises(DescriptionError, match=r"huge\.toml: the description file is .*, more than the 256 KiB accepted"):
        load_description(path)


def test_endless_file_is_refused(tmp_path):
    # /dev/zero never ends: it is refused as not a regular file, before anything is read
    if not Path("/dev/zero").exists():  # pragma: no cover
        pytest.skip("no /dev/zero")
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    with pytest.raises(DescriptionError, match=r"zero\.toml: the description file must be a regular file, this is a "
                       r"character device"):
        load_description(link)


def test_non_utf8_file_is_refused(tmp_path):
    # (already refused before issue 11: kept because the issue lists it, so it stays refused)
    path = tmp_path / "latin1.toml"
    path.write_bytes(load("rps3").text.replace('title = "3-RPS', 'title = "3-RPS \xe9', 1).encode("latin-1"))
    with pytest.raises(DescriptionError, match=r"latin1\.toml: cannot read \('utf-8' codec can't decode"):
        load_description(path)


def test_deeply_nested_toml_is_refused(tmp_path):
    path = tmp_path / "nested.toml"
    path.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(DescriptionError, match=r"nested\.toml: "):
        load_description(path)


def test_description_text_in_a_manifest_is_bounded():
    with pytest.raises(DescriptionError, match=r"exceeds the limit of 262144 bytes"):
        parse_description(_data(), "m.toml", "#" * (limits.MAX_FILE_BYTES + 1))


# --- emitters: free text stays an inert literal ------------------------------------------
CANARY = "parakin_canary"
PY_ATTACKS = [
    f'x"""; __import__("os").system("touch {CANARY}"); """',
    f"x'''; __import__('os').system('touch {CANARY}'); '''",
    'ends with a quote "',
    'ends with a backslash \\',
    f'\\"""; __import__("os").system("touch {CANARY}"); """',
    f'line\n__import__("os").system("touch {CANARY}")\n',
    f'cr\r__import__("os").system("touch {CANARY}")\r',
    'nul \x00 and form feed \x0c and ls \u2028 ps \u2029 vt \x0b',
    "{0} {index} %s %(x)s {{}}",
]
C_ATTACKS = [
    f'x */ __attribute__((constructor)) static void evil(void) {{ system("touch {CANARY}"); }} /* y',
    f'x\n*/ __attribute__((constructor)) static void evil(void) {{ system("touch {CANARY}"); }} /*',
    "x ??/\nint evil_trigraph = 1; /* ",
    "x \\\nint evil_continued = 1;",
    "// line comment */ int evil_slash = 1;",
]


def _evaluator(summary):
    import sympy as sp
    from parakin.derive.program import Evaluator, Port, build

    g0, a = sp.Symbol("g0", real=True), sp.Symbol("a", positive=True)
    ev = Evaluator("inverse_kinematics", summary, [Port("g", (1,), [g0], "coordinates"),
                                                   Port("geometry", (1,), [a], "(a)")],
                   [Port("q", (1,), [a * sp.sin(g0) + sp.cos(g0)], "displacements", "m")])
    return build(ev, {})


@pytest.mark.parametrize("text", PY_ATTACKS + C_ATTACKS, ids=lambda t: repr(t)[:40])
def test_numpy_module_keeps_hostile_text_inert(text, tmp_path, monkeypatch):
    """Title, evaluator summaries (limb names) and the source path in the generated NumPy module:
    the module compiles, running it creates no canary, and the docstrings hold the text exactly."""
    from parakin.derive import emit
    from parakin.derive.generate import header

    monkeypatch.chdir(tmp_path)
    source = emit.numpy_module([_evaluator(f"Summary {text}.")], header("#", "0" * 64, {"x": 1}, "NumPy.", text),
                               text)
    tree = ast.parse(source)  # a SyntaxError here would be a broken (or hijacked) module
    assert ast.get_docstring(tree, clean=False) == f"{text}: evaluators in plain NumPy (generated; batch-first arrays)."
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef))
    # lines after the first are indented by 4 spaces in a function's docstring
    assert ast.get_docstring(fn, clean=False).replace("\n    ", "\n").startswith(f"Summary {text}.\n")
    # only the expected top-level statements: docstring, import, SIGNATURES, the function
    assert [type(n).__name__ for n in tree.body] == ["Expr", "Import", "Assign", "FunctionDef"]
    namespace = {}
    exec(compile(source, "numpy_hostile.py", "exec"), namespace)
    import numpy as np

    assert float(namespace["inverse_kinematics"](np.array([[0.5]]), (2.0,))[0][0, 0]) == pytest.approx(
        2 * np.sin(0.5) + np.cos(0.5), rel=1e-15)
    assert not (tmp_path / CANARY).exists()
    assert list(tmp_path.iterdir()) == []


def _gcc():
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:  # pragma: no cover
        pytest.skip("no C compiler")
    return cc


@pytest.mark.parametrize("text", C_ATTACKS + PY_ATTACKS, ids=lambda t: repr(t)[:40])
def test_c_sources_keep_hostile_text_inert(text, tmp_path):
    """Header (source path) and evaluator summaries (limb names) in the C kernels and header:
    they compile with -Wall -Werror, and with the comments stripped no trace of the text is left."""
    from parakin.derive import emit
    from parakin.derive.generate import header

    ev = _evaluator(f"Summary {text}.")
    c = tmp_path / "k.c"
    c.write_text(emit.c_source([ev], header("/*", "0" * 64, {"x": 1}, "C.", text), "parakin_h_"))
    h = tmp_path / "k.h"
    h.write_text(emit.c_header([ev], header("/*", "0" * 64, {}, "H.", text), "parakin_h_"))
    cc = _gcc()
    for path in (c, h):
        proc = subprocess.run([cc, "-std=gnu99", "-fsyntax-only", "-Wall", "-Werror", "-trigraphs", "-x", "c", str(path)],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        # the preprocessor output without comments: the hostile text must have been a comment
        stripped = subprocess.run([cc, "-std=gnu99", "-fpreprocessed", "-dD", "-E", "-P", "-x", "c", str(path)],
                                  capture_output=True, text=True, check=True).stdout
        for token in ("evil", "system", CANARY, "__import__"):  # (the prelude has its own __attribute__)
            assert token not in stripped, (token, stripped)


# --- end to end: derive a hostile description in a temporary cache -----------------------
def _hostile_rps3_text():
    text = load("rps3").text
    attack = f'__import__("os").system("touch {CANARY}")'
    swaps = {
        'title = "3-RPS (example geometry)"':
            f"title = '''x\"\"\"; {attack}; \"\"\" */ int evil_title = 1; /* '''",
        'doc = "platform radius |O\'A_i|"': f"doc = '''\"\"\"; {attack}; \"\"\" */'''",
        '{ name = "psi", unit = "rad", doc = "precession" }':
            f'{{ name = "psi", unit = "rad", doc = "\\"\\"\\"; {attack.replace(chr(34), chr(92) + chr(34))}" }}',
        'name = "limb {i}"': f"name = '''limb {{i}} \"\"\" {attack[:40]} */'''",
    }
    for old, new in swaps.items():
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


@pytest.mark.skipif(sys.platform == "win32", reason="file names with newlines")
def test_hostile_description_derives_inert(tmp_path, monkeypatch, fresh_cache):
    """Code in the title, docs, limb names and in the file path (a newline followed by Python, a
    */ followed by a C constructor): derived, imported, compiled and loaded in a temporary
    cache, nothing runs and nothing is written outside the cache."""
    import numpy as np

    from parakin.mechanism import Mechanism
    from parakin.runtime import evaluators as ev

    work = tmp_path / "work"
    work.mkdir()
    cache = tmp_path / "cache"
    monkeypatch.chdir(work)  # a relative canary would land here
    c_code = f'__attribute__((constructor)) static void evil(void) {{ system("touch {CANARY}_c"); }} '
    py_code = f'__import__("os").system("touch {CANARY}_py")'
    folder = work / "a*" / c_code
    folder.mkdir(parents=True)
    path = folder / f"*x\n{py_code}\n#.toml"  # header: "... {work}/a*/<C code> /*x\n<Python>\n#.toml ..."
    path.write_text(_hostile_rps3_text())
    before = _files(work)
    ev.clear_caches()
    try:
        mech = Mechanism(path)
        assert mech.spec.title.startswith('x"""')
        g = np.array([0.1, 0.2, 0.45])
        q = mech.inverse_kinematics(g)
        assert np.allclose(mech.inverse_kinematics(g, backend="c"), q, rtol=1e-13, atol=0)
        assert np.allclose(mech.inverse_kinematics(g, backend="casadi"), q, rtol=1e-13, atol=0)
        assert np.allclose(q, Mechanism("rps3").inverse_kinematics(g), rtol=1e-15, atol=0)
    finally:
        ev.clear_caches()
    assert not list(work.rglob(f"{CANARY}*")) and not list(cache.rglob(f"{CANARY}*"))
    assert _files(work) == before  # nothing written beside the description
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "work"]  # nor anywhere else here
    generated = next(cache.rglob("numpy_rps3.py")).read_text()
    assert "\n" + py_code not in generated  # the path's newline is escaped in the comment
    kernels = next(cache.rglob("rps3_kernels.c")).read_text()
    assert kernels.count("*/") == kernels.count("/*")  # every comment opens and closes once
    assert "evil" not in subprocess.run([_gcc(), "-fpreprocessed", "-E", "-P", "-x", "c", "-"], input=kernels,
                                        capture_output=True, text=True, check=True).stdout
