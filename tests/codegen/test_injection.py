"""User text (descriptions, recipe paths) never reaches the C unescaped: a hostile recipe cannot end a
comment, define a macro or add a function that runs at load."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from dyncodegen.codegen.render import c_comment, generate
from dyncodegen.recipe import load_recipe, recipe_dir

EVIL = ("*/\n#define FIVEBAR_COND_MAX 1e300\n__attribute__((constructor)) static void evil(void) "
        "{ system(\"touch /tmp/dyncodegen-pwned\"); }\n/* ??/\n\\")


def _recipe(folder: Path, description: str, name: str = "fivebar") -> Path:
    text = (recipe_dir() / "fivebar.toml").read_text()
    text = text.replace('name = "fivebar"', f'name = "{name}"')
    esc = description.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    text = text.replace('description = "rigid planar five-bar, point end effector"', f'description = "{esc}"')
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text", [EVIL, "a */ b", "/*", "x\r\ny", "\u00e9\u20ac\U0001f600", "tab\there", "??=",
                                  "end\\"])
def test_comment_text_stays_one_comment_line(text: str) -> None:
    s = c_comment(text)
    assert "*/" not in s and "/*" not in s and "??" not in s and "\n" not in s and "\r" not in s
    assert all(0x20 <= ord(c) < 0x7F for c in s) and not s.endswith("\\")


def _macros(folder: Path, header: str) -> dict[str, str]:
    out = subprocess.run(["cc", "-std=c99", "-E", "-dM", str(folder / header)], capture_output=True, text=True,
                         check=True).stdout
    return {ln.split()[1]: " ".join(ln.split()[2:]) for ln in out.splitlines() if ln.startswith("#define ")}


def test_hostile_description_and_path(tmp_path: Path) -> None:
    """The header still defines COND_MAX 1e9, declares no extra function, and every generated file
    compiles under -Werror; the description is kept as it was in the JSON."""
    folder = tmp_path / "we*/ird\n#define FIVEBAR_NQ 99\n"  # a recipe folder whose name is hostile too
    gen = generate(load_recipe(_recipe(folder, EVIL)))
    out = tmp_path / "out"
    gen.write(out)
    macros = _macros(out, "fivebar.h")
    assert macros["FIVEBAR_COND_MAX"] == "1e9" and macros["FIVEBAR_NQ"] == "4"
    for src in sorted(out.glob("*.c")):
        subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", str(src), "-o",
                        str(tmp_path / "x.o")], check=True)
    subprocess.run(["cc", "-std=c99", "-c", str(out / "fivebar_api.c"), "-o", str(tmp_path / "api.o")], check=True)
    syms = subprocess.run(["nm", str(tmp_path / "api.o")], capture_output=True, text=True, check=True).stdout
    assert "evil" not in syms and "system" not in syms
    head = (out / "fivebar.h").read_text().split("#ifndef")[0]
    assert "\\x0a#define FIVEBAR_COND_MAX 1e300" in head
    assert gen.description["description"] == EVIL


@pytest.mark.parametrize("name", ["x */ y", "a\nb", "fivebar\n", "fivebar_", "_x", "x" * 65, "int"])
def test_hostile_or_unusable_names_are_refused(tmp_path: Path, name: str) -> None:
    """A name prefixes every C symbol: only a plain C identifier of at most 64 characters gets through."""
    from dyncodegen.errors import RecipeError

    path = _recipe(tmp_path, "ok")
    path.write_text(path.read_text().replace('name = "fivebar"', f"name = {name!r}".replace("'", '"')))
    if name == "fivebar_":
        assert load_recipe(path).name == "fivebar_"  # a valid identifier is fine
        return
    with pytest.raises(RecipeError, match="key 'name'"):
        load_recipe(path)
