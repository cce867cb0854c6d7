"""docs/missions.md says what the code does: its key tables are the schema's keys, its table of
examples is the shipped examples, its grid-file format is the loader's, and the example
missions name their data files as the loader finds them."""

import re
from pathlib import Path

import numpy as np
import pytest

from hopmission.bundled import list_examples
from hopmission.planner import mission as schema
from hopmission.planner.errors import MissionError
from hopmission.planner.io.schema import doc_table, key_tables
from hopmission.planner.mission import load_mission
from hopmission.planner.world.terrain import mission_kinds

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "missions.md"
MISSIONS = ROOT / "missions"


def text():
    return DOC.read_text(encoding="utf-8")


def part(heading):
    """The text under ``heading`` (a whole line) up to the next heading of its level or
    above."""
    t = text()
    level = heading.split(" ")[0]
    start = t.index(f"\n{heading}\n") + len(heading) + 2
    ends = [m.start() for m in re.finditer(r"\n(#+) ", t[start:]) if len(m.group(1)) <= len(level)]
    return t[start:start + ends[0]] if ends else t[start:]


def table(body):
    """The rows (lists of cells) of the first Markdown table in ``body``, header and rule
    dropped."""
    lines = [ln for ln in body.splitlines() if ln.startswith("|")]
    rows = [[c.strip() for c in re.split(r"(?<!\\)\|", ln)[1:-1]] for ln in lines]
    assert rows and set(rows[1][0]) <= {"-", ":"}, body[:200]
    return rows[2:]


def key(cell):
    m = re.fullmatch(r"`([^`]+)`", cell)
    assert m, cell
    return m.group(1)


def test_the_top_level_table_lists_every_key_the_loader_reads():
    keys = [key(r[0]) for r in table(part("### Top level"))]
    assert sorted(keys) == sorted(schema._TOP_KEYS)  # each once
    assert set(schema.SECTIONS) <= set(keys)  # every mapping section among them


@pytest.mark.parametrize("heading", list(key_tables()))
def test_each_key_table_is_the_one_its_declarations_generate(heading):
    """The key tables (keys, types, defaults, ranges, meanings) come from the key declarations
    the loader validates with, the terrain kinds' included."""
    assert doc_table(text(), heading) == key_tables()[heading], (
        "the table differs from its declarations; regenerate it with "
        "`python -m hopmission.planner.io.schema docs/missions.md`")


def test_every_section_and_every_terrain_kind_has_a_table():
    headings = set(key_tables())
    assert {f"### `{name}`" for name in schema.SECTIONS} | {"### `terrain`"} <= headings
    kinds = [key(r[0]) for r in table(part("### `terrain`")) if r[0]]
    assert kinds == list(mission_kinds())


def test_the_variants_overrides_are_the_keys_a_variant_may_set():
    m = re.search(r"The overrides may be any of (.*?)\. ", part("### `variants` (extension)"),
                  flags=re.S)
    named = re.findall(r"`([a-z_]+)`", m.group(1))
    assert named == [k for k in schema._VARIANT_KEYS if k != "label"]


def test_the_coordinate_convention_is_stated_before_the_reference():
    head = text()[:text().index("\n## Mission file reference\n")]
    assert "x east,\ny north, z up, in metres" in head or "x east, y north, z up, in metres" in \
        " ".join(head.split())
    assert "Angles in the file are in degrees" in " ".join(head.split())


def examples_table():
    return {key(r[0]): r for r in table(part("## The example missions"))}


def test_the_examples_table_is_every_shipped_example():
    assert set(examples_table()) == {e.path for e in list_examples()}


@pytest.mark.parametrize("path", sorted(e.path for e in list_examples()))
def test_an_examples_row_says_its_gravity_and_hops_and_names_files_that_exist(path):
    _, terrain, gravity, hops, _ = examples_table()[path]
    m = load_mission(MISSIONS / path)
    assert float(re.match(r"[\d.]+", gravity).group()) == pytest.approx(m.gravity)
    assert int(re.match(r"\d+", hops).group()) == len(m.waypoints) - 1
    for name in re.findall(r"`((?:\.\./)?data/[^`]+)`", terrain):
        assert (MISSIONS / path).parent.joinpath(name).is_file(), name  # relative to the file


# ---- the grid-file format, as documented ---------------------------------------------------

def mission_on(tmp_path, file, **extra):
    keys = "".join(f", {k}: {v}" for k, v in extra.items())
    (tmp_path / "m.yaml").write_text(
        "name: grid\ngravity: 1.62\n"
        f"terrain: {{type: heightmap, file: {file}, origin: [100, 200], cell_size: [2, 3]{keys}}}\n"
        "waypoints: [[101, 201], [103, 202]]\n")
    return load_mission(tmp_path / "m.yaml")


def test_a_csvs_first_line_is_the_southern_row_and_its_first_value_the_western_point(tmp_path):
    (tmp_path / "g.csv").write_text("# heights (m), south row first\n"
                                    "0, 1, 2   # y = 200\n"
                                    "\n"
                                    "10,11,12\n"
                                    "20,21,22\n")
    t = mission_on(tmp_path, "g.csv").terrain
    assert float(t.height(100.0, 200.0)) == pytest.approx(0.0)    # south-west
    assert float(t.height(104.0, 200.0)) == pytest.approx(2.0)    # south-east
    assert float(t.height(100.0, 206.0)) == pytest.approx(20.0)   # north-west
    assert float(t.height(104.0, 206.0)) == pytest.approx(22.0)   # north-east
    np.save(tmp_path / "g.npy", np.loadtxt(tmp_path / "g.csv", delimiter=","))
    u = mission_on(tmp_path, "g.npy").terrain  # the same grid as .npy: the same terrain
    for x, y in [(100.0, 200.0), (103.3, 204.1), (104.0, 206.0)]:
        assert float(u.height(x, y)) == float(t.height(x, y))


def test_a_csv_without_commas_is_split_on_whitespace(tmp_path):
    (tmp_path / "g.csv").write_text("0 1\t2\n10  11 12\n")
    assert float(mission_on(tmp_path, "g.csv").terrain.height(104.0, 203.0)) == 12.0


@pytest.mark.parametrize("body,why", [
    ("x,y,z\n0,1,2\n10,11,12\n", "not a grid of numbers"),          # a header line
    ("0,1,2,\n10,11,12,\n", "not a grid of numbers"),               # trailing commas
    ('"0","1","2"\n10,11,12\n', "not a grid of numbers"),           # quoted values
    ("0,1,2\n10,11\n", "not a grid of numbers"),                    # ragged rows
    ("0,nan,2\n10,11,12\n", "non-finite value nan at row 0, column 1"),
])
def test_a_csv_outside_the_format_is_refused_naming_the_field(tmp_path, body, why):
    (tmp_path / "g.csv").write_text(body)
    with pytest.raises(MissionError, match=r"m\.yaml:3: terrain\.file: .*" + re.escape(why)):
        mission_on(tmp_path, "g.csv")


# ---- the example missions name their data as the loader resolves it -----------------------

MISSION_FILES = sorted(MISSIONS.glob("*.yaml")) + sorted((MISSIONS / "examples").glob("*.yaml"))


@pytest.mark.parametrize("path", MISSION_FILES, ids=lambda p: p.relative_to(MISSIONS).as_posix())
def test_mission_comments_name_data_files_relative_to_the_mission_file(path):
    """``hopmission examples --copy DIR`` writes ``DIR/data/``, and the loader resolves a path
    against the mission file's folder: a comment names a data file the same way."""
    comments = [ln.split("#", 1)[1] for ln in path.read_text(encoding="utf-8").splitlines()
                if "#" in ln]
    named = [n for c in comments for n in re.findall(r"[\w./-]*data/[\w.-]+\.\w+", c)]
    for name in named:
        assert not name.startswith("missions/"), name
        assert path.parent.joinpath(name).is_file(), name


def test_every_example_is_a_pytest_scenario():
    """The README says every example mission carries the marker and expectations."""
    for e in list_examples():
        head = (MISSIONS / e.path).read_text(encoding="utf-8")
        assert re.search(r"^hopmission: 1\b", head, flags=re.M), e.path
        assert re.search(r"^expect:", head, flags=re.M), e.path


def test_relative_paths_resolve_against_the_mission_files_folder(tmp_path, monkeypatch):
    (tmp_path / "site" / "data").mkdir(parents=True)
    np.save(tmp_path / "site" / "data" / "g.npy", np.zeros((3, 3)))
    (tmp_path / "site" / "m.yaml").write_text(
        "name: rel\ngravity: 1.62\nterrain: {type: heightmap, file: data/g.npy}\n"
        "waypoints: [[0, 0], [1, 1]]\n")
    monkeypatch.chdir(tmp_path)  # not the mission's folder
    m = load_mission("site/m.yaml")
    assert Path(m.terrain_spec["file"]) == (tmp_path / "site" / "data" / "g.npy").resolve()
