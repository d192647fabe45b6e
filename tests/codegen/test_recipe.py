"""Recipes: every refusal names the file, the key and the reason."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

import dyncodegen as dc
from dyncodegen.errors import RecipeError
from dyncodegen.recipe import load_recipe, recipe_dir

GOOD = (recipe_dir() / "fivebar_elastic.toml").read_text()


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "r.toml"
    p.write_text(text)
    return p


def refused(tmp_path: Path, text: str) -> RecipeError:
    path = write(tmp_path, text)
    with pytest.raises(RecipeError) as exc:
        load_recipe(path)
    assert str(path) in str(exc.value)
    return exc.value


def test_shipped_recipes_load() -> None:
    for name in ("fivebar", "fivebar_elastic"):
        r = load_recipe(name)
        assert r.name == name and r.methods == ["lda", "scdd", "scdd_lagged", "kkt"]


@pytest.mark.parametrize("old,new,key,words", [
    ('description =', 'colour = "red"\ndescription =', "colour", "unknown key"),
    ("c = 5.464e6", "c = 5.464e6\nfoo = 1.0", "parameters.foo", "unknown parameter"),
    ("m1 = 1.5 ", "", "parameters.m1", "missing"),
    ("m1 = 1.5 ", 'm1 = "heavy" ', "parameters.m1", "must be a number"),
    ("m1 = 1.5 ", "m1 = true ", "parameters.m1", "must be a number"),
    ("m1 = 1.5 ", "m1 = -1.5 ", "parameters.m1", "must be >= 0"),
    ("l1 = 0.3 ", "l1 = 0.0 ", "parameters.l1", "must be > 0"),
    ("l1 = 0.3 ", "l1 = nan ", "parameters.l1", "finite"),
    ('name = "fivebar_elastic"', 'name = "five-bar"', "name", "valid C identifier"),
    ('name = "fivebar_elastic"', 'name = "double"', "name", "valid C identifier"),
    ('name = "fivebar_elastic"', 'name = "2bar"', "name", "valid C identifier"),
    ('mechanism = "fivebar"', 'mechanism = "sixbar"', "mechanism", "unknown mechanism"),
    ("elastic = true", 'elastic = "yes"', "elastic", "true or false"),
    ('methods = ["lda", "scdd", "scdd_lagged", "kkt"]', 'methods = ["lda", "euler"]', "methods", "unknown method"),
    ('methods = ["lda", "scdd", "scdd_lagged", "kkt"]', "methods = []", "methods", "non-empty"),
    ('methods = ["lda", "scdd", "scdd_lagged", "kkt"]', 'methods = ["lda", "lda"]', "methods", "twice"),
    ("[parameters]", 'runtime_parameters = "some"\n[parameters]', "runtime_parameters", "one of 'inertial'"),
    ("[parameters]", "runtime_parameters = []\n[parameters]", "runtime_parameters", "non-empty list"),
    ("[parameters]", "runtime_parameters = [1]\n[parameters]", "runtime_parameters", "list of parameter names"),
    ("[parameters]", 'runtime_parameters = ["mp"]\n[parameters]', "runtime_parameters",
     "'mp' is not a parameter of this recipe"),
    ("[parameters]", 'runtime_parameters = ["n_ek"]\n[parameters]', "runtime_parameters", "structural counts"),
    ("[parameters]", 'runtime_parameters = ["me", "me"]\n[parameters]', "runtime_parameters", "more than once"),
])
def test_refusals(tmp_path: Path, old: str, new: str, key: str, words: str) -> None:
    assert old in GOOD
    err = refused(tmp_path, GOOD.replace(old, new, 1))
    assert err.key == key and words in err.reason, str(err)


def test_missing_top_level_key(tmp_path: Path) -> None:
    err = refused(tmp_path, GOOD.replace("elastic = true\n", ""))
    assert err.key == "elastic" and "missing" in err.reason


def test_not_toml(tmp_path: Path) -> None:
    err = refused(tmp_path, "name = \n")
    assert "not valid TOML" in err.reason


def test_unknown_recipe_name() -> None:
    with pytest.raises(RecipeError, match="no recipe of that name"):
        load_recipe("no_such_robot")


def test_params_override_checked() -> None:
    with pytest.raises(RecipeError, match=r"params argument: key 'params.me': must be > 0"):
        dc.load("fivebar", params={"me": 0.0})
    with pytest.raises(RecipeError, match="unknown parameter"):
        dc.load("fivebar", params={"c": 1.0})  # the rigid recipe has no stiffness


def test_runtime_parameters_resolve() -> None:
    """The named choices: "inertial" = the masses and inertias (units kg, kg m^2), "all" = every parameter
    but the structural counts, "standard" = pi itself; a list keeps the recipe's order."""
    text = GOOD.replace("[parameters]", 'runtime_parameters = "inertial"\n[parameters]')
    r = dc.recipe.parse(tomllib.loads(text), None)
    assert r.runtime == ("m1", "m2", "me", "Jm", "mj")
    r = dc.recipe.parse(tomllib.loads(text.replace('"inertial"', '"all"')), None)
    assert "n_ek" not in r.runtime and {"a", "l1", "c", "d", "g"} <= set(r.runtime)
    r = dc.recipe.parse(tomllib.loads(text.replace('"inertial"', '["me", "a"]')), None)
    assert r.runtime == ("a", "me")
    assert "runtime_parameters" in r.canonical() and "runtime_parameters" not in load_recipe("fivebar").canonical()


def test_a_parameter_the_builder_needs_as_a_number_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A builder that branches on a parameter's value cannot take it as a symbol: that parameter is named.
    (The shipped builders compute through mechanism.symmath and take every parameter; this one is the
    five-bar's behind a test on l1's value.)"""
    from dataclasses import replace

    from dyncodegen import mechanism

    real = mechanism.BUILDERS["fivebar"]

    def build(p, elastic, name="fivebar"):  # noqa: ANN001, ANN202
        if p["l1"] > 1.0:  # a branch on a number: refused for a symbol
            raise ValueError("too long")
        return real.build(p, elastic, name)

    monkeypatch.setitem(mechanism.BUILDERS, "fivebar", replace(real, build=build))
    text = (recipe_dir() / "fivebar.toml").read_text()
    path = write(tmp_path, text.replace("[parameters]", 'runtime_parameters = ["l1", "me"]\n[parameters]'))
    with pytest.raises(RecipeError, match="'l1' cannot be runtime parameters of this mechanism") as exc:
        load_recipe(path).bound_parts()
    assert exc.value.key == "runtime_parameters" and str(path) in str(exc.value)
