import json

from ilkit.data.jsonl import append_jsonl, read_jsonl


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
