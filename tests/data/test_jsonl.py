import json

import pytest

from ilkit.data.jsonl import append_jsonl, read_json_object, read_jsonl, write_json
from ilkit.errors import IlkitError


def test_a_torn_last_line_is_dropped_on_read_and_before_the_next_append(tmp_path):
    path = tmp_path / "log.jsonl"
    assert read_jsonl(path) == []
    append_jsonl(path, {"a": 1}, [])
    append_jsonl(path, {"a": 2}, read_jsonl(path))
    with open(path, "a") as f:
        f.write('{"a": 3, "b"')  # a kill while appending
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}]
    append_jsonl(path, {"a": 4}, read_jsonl(path))
    assert [json.loads(line) for line in path.read_text().splitlines()] == [{"a": 1}, {"a": 2}, {"a": 4}]


def test_write_json_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "bench.json"
    write_json(path, {"rounds": 1})
    write_json(path, {"rounds": 2, "seeds": [0, 1]})
    assert json.loads(path.read_text()) == {"rounds": 2, "seeds": [0, 1]} and [p.name for p in tmp_path.iterdir()] == ["bench.json"]


@pytest.mark.parametrize("content, message", [
    (b'{"a": 1,', "run x: config.json is not valid JSON (Expecting property name enclosed in double quotes at line 1)"),
    (b"\xff\xfe{}", "run x: config.json is not UTF-8 text"),
    (b"[1, 2]", "run x: config.json must hold a JSON object, got list"),
])
def test_read_json_object_names_the_file_in_one_line(tmp_path, content, message):
    path = tmp_path / "config.json"
    path.write_bytes(content)
    with pytest.raises(IlkitError) as e:
        read_json_object(path, "run x: config.json")
    assert str(e.value) == message
    path.write_text('{"a": [1]}')
    assert read_json_object(path, "run x: config.json") == {"a": [1]}
