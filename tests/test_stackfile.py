import json

import pytest

from hqpbench.exceptions import InputFileError
from hqpbench.stackfile import load_stack


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_yaml_and_json_give_the_same_levels(tmp_path):
    data = {"n": 2, "levels": [{"name": "a", "A": [[1, 0]], "b": [1]}, {"C": [[0, 1]], "d": [-3], "rho": 0.1}]}
    j = load_stack(write(tmp_path, "s.json", json.dumps(data)))
    y = load_stack(write(tmp_path, "s.yaml", "n: 2\nlevels:\n  - {name: a, A: [[1, 0]], b: [1]}\n"
                         "  - {C: [[0, 1]], d: [-3], rho: 0.1}\n"))
    assert [lv.name for lv in j.levels] == [lv.name for lv in y.levels] == ["a", "level 1"]
    assert y.levels[1].rho == 0.1 and y.levels[1].A.shape == (0, 2)


@pytest.mark.parametrize(
    "text, key, fragment",
    [
        ("levels: [", None, "invalid YAML"),
        ("[1, 2]", None, "expected a mapping"),
        ("n: 2", "levels", "missing"),
        ("levels: []", "levels", "non-empty list"),
        ("lvls: []\nlevels: [{A: [[1]], b: [1]}]", "lvls", "unknown key"),
        ("levels: [{A: [[1]], b: [1], rh0: 1}]", "levels[0].rh0", "unknown key"),
        ("levels: [{A: [[1]]}]", "levels[0].b", "A and b go together"),
        ("levels: [{A: [[1, x]], b: [1]}]", "levels[0].A", "found 'x'"),
        ("levels: [{A: [[1, .nan]], b: [1]}]", "levels[0]", "must be finite"),
        ("levels: [{A: [[1]], b: [1], rho: -1}]", "levels[0]", "rho=-1 must be in [0, 1000]"),
        ("n: 0\nlevels: [{A: [[1]], b: [1]}]", "n", "expected an integer in [1, 2000], got 0"),
        ("levels: [{A: [[1, 0]], b: [1]}, {A: [[1]], b: [1]}]", "levels", "different numbers"),
        ("min_norm: maybe\nlevels: [{A: [[1]], b: [1]}]", "min_norm", "true or false"),
    ],
)
def test_malformed_files_name_file_key_and_fix(tmp_path, text, key, fragment):
    path = write(tmp_path, "bad.yaml", text)
    with pytest.raises(InputFileError) as err:
        load_stack(path)
    msg = str(err.value)
    assert msg.startswith(str(path))
    if key:
        assert f": {key}: " in msg
    assert fragment in msg


def test_invalid_json_names_the_line(tmp_path):
    with pytest.raises(InputFileError, match="invalid JSON at line 2"):
        load_stack(write(tmp_path, "bad.json", '{"levels":\n [}'))


def test_yaml_tags_are_not_executed(tmp_path):
    path = write(tmp_path, "evil.yaml", "levels: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(InputFileError, match="invalid YAML"):
        load_stack(path)
