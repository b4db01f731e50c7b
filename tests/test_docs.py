"""The documentation's generated tables against the code (docs/hooks.py).

GitHub shows README.md without the MkDocs hook, so the README keeps copies of some generated
tables between ``<!-- gen: ... -->`` and ``<!-- /gen -->``; these tests fail when a copy no
longer matches the code (``python docs/hooks.py --readme`` rewrites them).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import re

import pytest

import stickslip
from stickslip import _native

from _helpers import ROOT


def _load_hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


hooks = _load_hooks()


def test_readme_tables_match_the_code():
    text = (ROOT / "README.md").read_text()
    blocks = hooks.readme_blocks(text)
    names = {re.match(r"<!-- gen: *([\w-]+)", old).group(1) for old, _ in blocks}
    assert {"env-card", "scenarios", "suite-results"} <= names
    for old, new in blocks:
        assert old == new, f"README.md's generated block is stale (run: python docs/hooks.py --readme):\n{new}"


def test_the_readme_quotes_the_committed_leaderboard():
    # the README's suite results are what docs/hooks.py makes of docs/benchmark/leaderboard.json
    import json

    from stickslip.training.report import best_of, fmt_cell

    text = (ROOT / "README.md").read_text()
    [(old, new)] = [b for b in hooks.readme_blocks(text) if b[0].startswith("<!-- gen: suite-results")]
    assert old == new, f"README.md's suite results are stale (run: python docs/hooks.py --readme):\n{new}"
    doc = json.loads((ROOT / "docs" / hooks.LEADERBOARD_JSON).read_text())
    lines = old.splitlines()
    assert lines[2].startswith(f"These figures were measured at commit `{doc['provenance']['measured_at']}`")
    assert doc["provenance"]["command"] in lines[2]
    for name, sc in doc["scenarios"].items():
        best, agent = best_of(sorted(sc["rows"], key=lambda r: r["rank"]))
        row = next(x for x in lines if x.startswith(f"| {name} |"))
        assert f"| {best['controller']} | {fmt_cell(best['severity_index'], 1)} |" in row, row
        assert agent is None or f"| {agent['controller']} | {fmt_cell(agent['severity_index'], 1)} |" in row, row
        assert f"* {sc['sentence']}" in lines
    # the section quotes no figure by hand beside the block: its prose (outside the block) has no IQM
    a = text.index("### The benchmark suite's results")
    section = text[a:text.index("\n## ", a)].replace(old, "")
    assert not re.search(r"\d\.\d{3} \[", section), "the suite section quotes a severity outside the generated block"


def test_a_stale_suite_block_is_caught(tmp_path, monkeypatch):
    # a leaderboard.json with another figure: the README's block no longer matches it
    import json

    doc = json.loads((ROOT / "docs" / hooks.LEADERBOARD_JSON).read_text())
    name = next(iter(doc["scenarios"]))
    for r in doc["scenarios"][name]["rows"]:
        r["severity_index"] = [x * 2 for x in r["severity_index"]]
    doc["provenance"] = {"measured_at": "abc1234", "command": "python -m stickslip.training.benchmark --suite all",
                         "versions": {"stickslip": "9.9"}, "wall": {"seconds": 5400.0, "calls": [{}, {}]}}
    (tmp_path / "docs" / "benchmark").mkdir(parents=True)
    (tmp_path / "docs" / hooks.LEADERBOARD_JSON).write_text(json.dumps(doc))
    text = (ROOT / "README.md").read_text()
    monkeypatch.setattr(hooks, "ROOT", tmp_path)
    [(old, new)] = [b for b in hooks.readme_blocks(text) if b[0].startswith("<!-- gen: suite-results")]
    assert old != new
    assert "commit `abc1234`" in new and "stickslip 9.9" in new and "wall time 1.50 h over 2 calls" in new
    assert "It records no versions" not in new  # said only of a leaderboard without its provenance


def test_a_stale_readme_block_is_caught():
    text = "<!-- gen: scenarios -->\n\n| id |\n|---|\n| `stickslip/Paper-v0` |\n\n<!-- /gen -->\n"
    [(old, new)] = hooks.readme_blocks(text)
    assert old != new and "stickslip/DeepWell-v1" in new


@pytest.mark.parametrize("name", sorted(_native.DEFAULTS))
def test_field_tables_have_every_field_with_its_default(name):
    classes = hooks._config_classes()
    if name not in classes:  # "simulate", "monte_carlo": options of functions, not dataclasses
        assert name in ("simulate", "monte_carlo")
        return
    cls = classes[name]
    rows = [r for r in hooks.fields_table(name).splitlines()[2:]]
    fields = dataclasses.fields(cls)
    assert [re.match(r"\| `(\w+)` \|", r).group(1) for r in rows] == [f.name for f in fields]
    for f, row in zip(fields, rows):
        if f.default is not dataclasses.MISSING and not isinstance(f.default, (tuple, str, bool)):
            # the table shows DEFAULTS; the dataclass reads the same value from there
            assert f"`{hooks.fmt(f.default)}`" in row, row
        assert "lambda" not in row and "_ENV" not in row and "_TD" not in row


def test_every_config_dataclass_is_tabled():
    assert set(hooks._config_classes()) == {
        "Section", "DrillString", "BitRock", "Params", "TopDrive", "RateOfPenetration", "RewardWeights", "Sensors", "EnvConfig",
        "DragBit", "AxialString", "Hook",
    }
    for name in hooks._config_classes():
        assert getattr(stickslip, name) is hooks._config_classes()[name]


def test_units_and_allowed_names_come_from_the_names_and_exported_tables():
    assert hooks.unit("stick_band_rad_s") == "rad/s"
    assert hooks.unit("inertia_kg_m2") == "kg·m²"
    assert hooks.unit("gamma_b_s_per_rad") == "s/rad"
    assert hooks.unit("noise_intensity", "S of eq. 13: spectral intensity, (N·m)²·s/rad.") == "(N·m)²·s/rad"
    row = [r for r in hooks.fields_table("TopDrive").splitlines() if r.startswith("| `mode`")][0]
    for m in _native.DRIVE_MODES:
        assert f'`"{m}"`' in row
    row = [r for r in hooks.fields_table("EnvConfig").splitlines() if r.startswith("| `observation`")][0]
    for m in _native.OBSERVATIONS:
        assert f'`"{m}"`' in row


def test_every_exported_range_is_a_field_of_its_dataclass_and_shown_in_its_table():
    # the paper model's parts too (Section, DrillString, Params, DragBit, AxialString, Hook)
    classes = hooks._config_classes()
    assert {"Section", "DrillString", "Params", "DragBit", "AxialString", "Hook"} <= set(_native.FIELD_BOUNDS)
    for cls_name, rows in _native.FIELD_BOUNDS.items():
        if cls_name in ("simulate", "monte_carlo"):  # keyword options: tabled under the function
            table = hooks.options_table(cls_name).splitlines()
            assert set(rows) == set(_native.DEFAULTS[cls_name]), cls_name
        elif cls_name in ("Reset", "FormationChange"):  # an episode's start: its ranges tabled under it
            table = hooks.bounds_table(cls_name).splitlines()
            assert set(rows) <= set(getattr(stickslip.env, cls_name)._fields), cls_name
        elif cls_name == "PdfGrid":  # monte_carlo's density grid (its bin counts): tabled under it
            table = hooks.bounds_table(cls_name).splitlines()
            assert set(rows) == {"n_q", "n_u"}
            assert set(rows) <= {f.name for f in dataclasses.fields(stickslip.PdfGrid)}
        else:
            names = [f.name for f in dataclasses.fields(classes[cls_name])]
            table = hooks.fields_table(cls_name).splitlines()
        for field, b in rows.items():
            if "." in field:  # EnvConfig's narrower range of a part's field: shown in the part's table
                part, name = field.split(".")
                assert cls_name == "EnvConfig" and part in names, (cls_name, field)
                part_cls = {p: c for c, p in hooks._PART_PREFIX.items()}[part + "."]
                row = next(r for r in hooks.fields_table(part_cls).splitlines() if r.startswith(f"| `{name}` |"))
                assert "earth frame" in row and hooks._bound_md(b) in row, row
                continue
            if table[0].startswith("| field | default"):
                assert field in names, (cls_name, field)
            row = next(r for r in table if r.startswith(f"| `{field}` |"))
            assert hooks._bound_md(b) in row, row
    row = next(r for r in hooks.fields_table("Params").splitlines() if r.startswith("| `dt_s` |"))
    assert "(0, ∞)" in row and "stability limit" in row


def test_field_docstrings_do_not_restate_their_defaults():
    # the generated tables show the default: a docstring that repeats it would go stale (a range
    # of typical values, "0.6–0.8", is the literature's, not the default)
    for cls_name, cls in hooks._config_classes().items():
        docs = hooks.field_docs(cls_name)
        for f in dataclasses.fields(cls):
            v = _native.DEFAULTS[cls_name].get(f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v in (0, 1):
                continue
            words = re.findall(r"[0-9][0-9.e+-]*", re.sub(r"[0-9.]+–[0-9.]+", "", docs.get(f.name, "")))
            assert hooks.fmt(v, True) not in words and hooks.fmt(v) not in words, (cls_name, f.name, v)


def test_scenario_and_observation_tables_follow_the_code():
    table = hooks.scenarios_table()
    for s in stickslip.SCENARIOS.values():
        line = [r for r in table.splitlines() if r.startswith(f"| `{s.id}` |")]
        assert len(line) == 1
        assert f'`"{s.config.observation}"` ({_native.OBS_DIMS[s.config.observation]})' in line[0]
        assert f"{hooks.fmt(s.config.episode_s, True)} s" in line[0]
    obs = hooks.observations_table()
    for name, n in _native.OBS_DIMS.items():
        assert f"({n},), float32)" in obs and f'`"{name}"`' in obs
    deep = hooks.scenario_fields("DeepWell")
    assert "| `wob_min_n` | `2e5` | `1e5` | N |" in deep
    assert "`episode_mean_rop_m_s`" in hooks.episode_keys()
    assert len(hooks.info_keys().splitlines()) == 2 + len(_native.INFO_KEYS)


@pytest.mark.parametrize("kind", _native.OBSERVATIONS)
def test_the_observation_entries_table_lists_every_entry_of_the_export(kind):
    table = hooks.observation_entries(kind)
    rows = table.splitlines()[2:]
    names = _native.OBSERVATION_ENTRIES[kind]
    assert len(rows) == len(names) == _native.OBS_DIMS[kind]
    spec = next(o for o in _native.OBSERVATION_TABLE if o["name"] == kind)
    for i, (row, name, entry) in enumerate(zip(rows, names, spec["entries"])):
        assert row.startswith(f"| {i} | `{name}` |"), row
        norm = entry["normalised_by"]
        assert (f"`{norm}`" if norm != "-" else "–") in row
    # the downhole form lists the surface entries in one row, then each downhole entry with its index
    short = hooks.observation_entries(kind, "downhole").splitlines()[2:]
    base = _native.OBS_BASE_DIM
    assert all(f"`{n}`" in short[0] for n in names[:base])
    assert [r.split(" | ")[1] for r in short[1:]] == [f"`{n}`" for n in names[base:]]
    with pytest.raises(KeyError, match="the kinds are"):
        hooks.observation_entries("no_such_kind")


def test_the_drive_modes_table_lists_every_mode_and_gain_of_the_export():
    table = hooks.drive_modes_table()
    lines = table.splitlines()
    for spec in _native.DRIVE_MODE_TABLE:
        [head] = [r for r in lines if r.startswith(f'| `"{spec["name"]}"` | {hooks._doc_md(spec["doc"])} |')]
        assert ("| yes |" in head) == spec["inner_stiff_pi"]
        for p in spec["gains"] + spec["tuning"]:
            tag = " (tuning)" if p in spec["tuning"] else ""
            [row] = [r for r in lines if r.startswith(f'| `"{spec["name"]}"` | `{p["field"]}`{tag} |')]
            assert f"[{hooks.fmt(p['min'], True)}, {hooks.fmt(p['max'], True)}]" in row
            assert f"`{hooks.fmt(_native.DEFAULTS['TopDrive'][p['field']])}`" in row
        for x in spec["state"]:
            assert f"`{x}`" in head
    # the API field table of TopDrive gives each gain the table's range in its "allowed" column
    fields = hooks.fields_table("TopDrive").splitlines()
    for spec in _native.DRIVE_MODE_TABLE:
        for p in spec["gains"] + spec["tuning"]:
            [row] = [r for r in fields if r.startswith(f'| `{p["field"]}` |')]
            assert f"[{hooks.fmt(p['min'], True)}, {hooks.fmt(p['max'], True)}] ({hooks._SOURCE % 'DRIVE_MODE_TABLE'}, `{spec['name']}`)" in row


def test_the_env_pages_generate_the_observation_and_drive_tables():
    page = (ROOT / "docs" / "envs" / "drillstring-v0.md").read_text()
    assert "<!-- gen: observation-entries full -->" in page and "<!-- gen: drive-modes -->" in page
    assert "| 0–2 |" not in page, "a hand copy of the observation entries is left"
    out = hooks.render(page)
    for name in _native.OBSERVATION_ENTRIES["full"]:
        assert f"`{name}`" in out
    scen = hooks.render((ROOT / "docs" / "envs" / "scenarios.md").read_text())
    for name in _native.OBSERVATION_ENTRIES["telemetry"]:
        assert f"`{name}`" in scen


def test_values_in_the_text():
    assert hooks.render("{{ simulate.paper_stick_band_rad_s }}") == hooks.fmt(
        _native.DEFAULTS["simulate"]["paper_stick_band_rad_s"], True
    )
    assert hooks.render("{{ EnvConfig.warmup_s }} s") == f"{hooks.fmt(stickslip.EnvConfig().warmup_s, True)} s"
    assert hooks.render("{{ scenario DeepWell.wob_min_n }}") == "2e5"
    assert hooks.render("{{ DrillString.sections[0].length_m }}") == "1000"
    from stickslip import evaluation

    assert hooks.render("{{ const evaluation.SUPPRESS_WINDOW_S }}") == hooks.fmt(evaluation.SUPPRESS_WINDOW_S, True)
    with pytest.raises(KeyError, match="names no constant"):
        hooks.render("{{ const evaluation.NO_SUCH_CONSTANT }}")
    with pytest.raises(KeyError, match="names no value"):
        hooks.render("{{ EnvConfig.no_such_field }}")
    with pytest.raises(KeyError, match="unknown generated table"):
        hooks.render("<!-- gen: no-such-table -->")


def test_every_page_renders_and_no_hand_copy_is_left():
    for page in sorted((ROOT / "docs").rglob("*.md")):
        text = page.read_text()
        out = hooks.render(text)
        assert "{{" not in out and "<!-- gen:" not in out, page
    model = hooks.render((ROOT / "docs" / "model.md").read_text())
    band = hooks.fmt(_native.DEFAULTS["simulate"]["paper_stick_band_rad_s"], True)
    assert f"`paper_stick_band_rad_s` = {band} rad/s" in model


def test_equations_become_mathml_offline():
    html = '<p><span class="arithmatex">\\(\\mu_2 = \\mu_{cb} &lt; 1\\)</span></p>' \
           '<div class="arithmatex">\\[C = \\alpha M + \\beta K\\]</div>'
    out = hooks.math_to_mathml(html)
    assert "arithmatex" not in out and out.count("<math") == 2 and 'display="block"' in out
    assert "<mo>&#x0003C;</mo>" in out  # the TeX's "<" (escaped in the HTML) is a MathML operator
    assert "<mi>𝒩</mi>" in hooks._mathml("U \\sim \\mathcal N(0, 1)", "inline")  # Chromium ignores mathvariant
    tex = re.compile(r"\\\((.+?)\\\)|\\\[(.+?)\\\]", re.S)
    n = 0
    for page in sorted((ROOT / "docs").rglob("*.md")):
        for m in tex.finditer(hooks.render(page.read_text())):
            hooks._mathml(m.group(1) or m.group(2), "inline")
            n += 1
    assert n > 50


def test_remote_loads_are_found(tmp_path):
    (tmp_path / "a.html").write_text('<script src="https://cdn.example/x.js"></script>'
                                     '<link rel="stylesheet" href="//fonts.example/css">'
                                     '<link rel="canonical" href="https://example.org/">')
    (tmp_path / "hooks.py").write_text("")
    bad = hooks.remote_loads(tmp_path)
    assert len(bad) == 3 and any("published" in b for b in bad)
    (tmp_path / "a.html").write_text('<script src="assets/x.js"></script><a href="https://example.org">x</a>')
    (tmp_path / "hooks.py").unlink()
    assert hooks.remote_loads(tmp_path) == []


def test_api_pages_table_every_config_field_instead_of_its_default_expression():
    griffe = pytest.importorskip("griffe")
    ext = griffe.load_extensions(str(ROOT / "docs" / "hooks.py") + ":ConfigTables")
    pkg = griffe.load("stickslip", search_paths=[str(ROOT / "envs")], extensions=ext, allow_inspection=False)
    for name, cls in hooks._config_classes().items():
        doc = hooks._find_class(pkg, name)
        assert doc is not None, name
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in doc.docstring.value, (name, f.name)
            assert f.name not in doc.members  # no entry showing `_ENV['...']` or a lambda
    simulate = hooks._find_function(pkg, "simulate")
    assert simulate.path == "stickslip.model.simulate"
    assert "`paper_stick_band_rad_s`" in simulate.docstring.value


def test_the_leaderboard_nav_entry_is_dropped_while_the_file_is_missing(tmp_path):
    nav = [{"Home": "index.md"}, {"Benchmark": [{"The benchmark suite": "suite.md"}, {"Leaderboard": hooks.LEADERBOARD}]}]
    out = hooks.on_config({"nav": nav, "docs_dir": str(tmp_path)})["nav"]
    assert out == [{"Home": "index.md"}, {"Benchmark": [{"The benchmark suite": "suite.md"}]}]
    (tmp_path / "benchmark").mkdir()
    (tmp_path / hooks.LEADERBOARD).write_text("# x\n")
    nav2 = [{"Benchmark": [{"Leaderboard": hooks.LEADERBOARD}]}]
    assert hooks.on_config({"nav": nav2, "docs_dir": str(tmp_path)})["nav"] == nav2
