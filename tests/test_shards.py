"""Shards round-trip bit-exactly, are verified member by member, and are written atomically."""

import os
import signal
import subprocess
import sys
import tarfile
import textwrap
import time

import numpy as np
import pytest
from click.testing import CliRunner

from datagen.cli import main as datagen_cli
from relief.shards import (
    ShardError,
    ShardWriter,
    index_path_for,
    iter_dataset,
    iter_samples,
    list_shards,
    read_index,
    verify_dataset,
    verify_shard,
    write_shard,
)


def _assert_same(a, b):
    assert a.key == b.key and a.meta == b.meta
    assert len(a.photos) == len(b.photos)
    for x, y in zip(a.photos, b.photos):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    for name in ("mask", "depth", "height", "albedo", "normals"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None
            continue
        assert x.dtype == y.dtype and x.shape == y.shape
        assert x.tobytes() == y.tobytes(), name  # bit-exact, inf and NaN included


def test_round_trip_is_bit_exact(tmp_path, samples):
    shard = write_shard(tmp_path / "shard-000000.tar", samples, meta={"config": {"scenes": 2}})
    back = list(iter_samples(shard))
    assert len(back) == len(samples)
    for a, b in zip(samples, back):
        _assert_same(a, b)
    assert verify_shard(shard) == []
    assert read_index(shard)["meta"] == {"config": {"scenes": 2}}


def test_shards_are_plain_webdataset_tars(tmp_path, samples):
    shard = write_shard(tmp_path / "shard-000000.tar", samples[:2])
    with tarfile.open(shard) as tar:
        names = tar.getnames()
    assert names[:6] == [
        "scene0000_view00.json", "scene0000_view00.photo0.png", "scene0000_view00.photo1.png",
        "scene0000_view00.mask.png", "scene0000_view00.depth.exr", "scene0000_view00.albedo.exr",
    ]
    index = read_index(shard)
    data = shard.read_bytes()
    for member in index["members"]:  # offsets allow random access
        chunk = data[member["offset"]:member["offset"] + member["size"]]
        import hashlib
        assert hashlib.sha256(chunk).hexdigest() == member["sha256"]


def test_same_samples_give_identical_bytes(tmp_path, samples):
    a = write_shard(tmp_path / "a" / "s.tar", samples)
    b = write_shard(tmp_path / "b" / "s.tar", samples)
    assert a.read_bytes() == b.read_bytes()


def test_flipped_byte_is_detected_and_named(tmp_path, samples):
    shard = write_shard(tmp_path / "shard-000000.tar", samples)
    member = read_index(shard)["members"][9]
    data = bytearray(shard.read_bytes())
    data[member["offset"] + member["size"] // 2] ^= 0x01
    shard.write_bytes(bytes(data))
    problems = verify_shard(shard)
    assert len(problems) == 1
    assert member["name"] in problems[0] and "checksum" in problems[0]


def test_truncated_shard_is_detected(tmp_path, samples):
    shard = write_shard(tmp_path / "shard-000000.tar", samples)
    members = read_index(shard)["members"]
    cut = members[7]["offset"] + 10
    shard.write_bytes(shard.read_bytes()[:cut])
    problems = verify_shard(shard)
    assert any("truncated" in p for p in problems)
    assert any(members[7]["name"] in p for p in problems)
    with pytest.raises(ShardError):
        list(iter_samples(shard))


def test_missing_index_is_reported(tmp_path, samples):
    shard = write_shard(tmp_path / "shard-000000.tar", samples[:1])
    index_path_for(shard).unlink()
    assert "index" in verify_shard(shard)[0]


def test_an_exception_in_the_writer_leaves_nothing(tmp_path, samples):
    target = tmp_path / "shard-000000.tar"
    with pytest.raises(RuntimeError):
        with ShardWriter(target) as writer:
            writer.add(samples[0])
            raise RuntimeError("renderer crashed")
    assert list(tmp_path.iterdir()) == []


def test_a_killed_writer_leaves_no_complete_looking_shard(tmp_path):
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(os.path.dirname(__file__))!r})
        from conftest import make_sample
        from relief.shards import ShardWriter
        with ShardWriter({str(tmp_path / 'shard-000000.tar')!r}) as writer:
            for i in range(10**6):
                writer.add(make_sample(f"s{{i:07d}}", i))
                if i == 3:
                    print("writing", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert list_shards(tmp_path) == []
    assert not index_path_for(tmp_path / "shard-000000.tar").exists()
    report = verify_dataset(tmp_path)
    assert len(report) == 1 and "interrupted" in next(iter(report.values()))[0]


def test_duplicate_keys_and_bad_arrays_are_refused(tmp_path, samples):
    with pytest.raises(ValueError, match="already"):
        write_shard(tmp_path / "x.tar", [samples[0], samples[0]])
    bad = samples[1]
    bad.depth = bad.depth.astype(np.float64)
    with pytest.raises(ValueError, match="depth must be"):
        write_shard(tmp_path / "y.tar", [bad])


def test_dataset_reader_and_verify_command(tmp_path, samples):
    write_shard(tmp_path / "shard-000000.tar", samples[:3])
    write_shard(tmp_path / "shard-000001.tar", samples[3:])
    assert [s.key for s in iter_dataset(tmp_path)] == [s.key for s in samples]
    runner = CliRunner()
    result = runner.invoke(datagen_cli, ["verify", str(tmp_path)])
    assert result.exit_code == 0, result.output
    second = tmp_path / "shard-000001.tar"
    data = bytearray(second.read_bytes())
    data[read_index(second)["members"][2]["offset"]] ^= 0xFF
    second.write_bytes(bytes(data))
    result = runner.invoke(datagen_cli, ["verify", str(tmp_path)])
    assert result.exit_code == 1
    assert "shard-000001.tar: member scene0001_view00.photo1.png fails its checksum" in result.output
