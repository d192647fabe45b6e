"""A user's own recipes: by path, from $DYNCODEGEN_RECIPES or --recipes DIR, listed with where each comes
from (a shadowed shipped recipe announced); output goes under the current folder, not the checkout."""

from __future__ import annotations

from pathlib import Path

import pytest

from dyncodegen import cli
from dyncodegen.errors import RecipeError
from dyncodegen.recipe import RECIPES_ENV, find_recipes, load_recipe, recipe_dir


def _own(folder: Path, name: str, me: float = 0.5) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    text = (recipe_dir() / "fivebar.toml").read_text().replace('name = "fivebar"', f'name = "{name}"')
    p = folder / f"{name}.toml"
    p.write_text(text.replace("me = 0.5 ", f"me = {me} "))
    return p


def test_search_path_and_shadowing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mine = tmp_path / "mine"
    _own(mine, "mybar")
    _own(mine, "fivebar", me=0.75)  # shadows the shipped one
    with pytest.raises(RecipeError, match="no recipe of that name"):
        load_recipe("mybar")
    monkeypatch.setenv(RECIPES_ENV, str(mine))
    assert load_recipe("mybar").path == mine / "mybar.toml"
    assert load_recipe("fivebar").parameters["me"] == 0.75
    found = {f.name: f for f in find_recipes()}
    assert found["fivebar"].origin == "user" and found["fivebar"].shadows == (recipe_dir() / "fivebar.toml",)
    assert found["hexa"].origin == "shipped" and found["mybar"].origin == "user"


def test_list_and_generate_with_recipes_option(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    mine = tmp_path / "mine"
    _own(mine, "mybar")
    _own(mine, "fivebar", me=0.75)
    monkeypatch.setenv(RECIPES_ENV, "")  # recorded, so what --recipes adds is undone after the test
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert cli.main(["list", "--recipes", str(mine)]) == 0
    out = capsys.readouterr().out
    assert f"[{mine / 'mybar.toml'}]" in out and "[gen/hexa.toml]" in out
    assert f"note: {mine / 'fivebar.toml'} shadows {recipe_dir() / 'fivebar.toml'}" in out
    assert cli.main(["generate", "mybar", "--recipes", str(mine)]) == 0
    assert (work / "generated" / "mybar" / "mybar.h").is_file()  # under the current folder
    header = (work / "generated" / "mybar" / "mybar.h").read_text()
    assert str(mine / "mybar.toml") in header.splitlines()[1]  # a user recipe shows its own path


def test_shipped_recipes_show_as_gen() -> None:
    assert load_recipe("fivebar").display_path == "gen/fivebar.toml"
    assert load_recipe(recipe_dir() / "hexa.toml").display_path == "gen/hexa.toml"
