"""Demonstration records, the HDF5 dataset file and the lazily reading torch Dataset."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from tubeaug.errors import ConfigError
from tubeaug.learning.data.dataset import PolicyDataset
from tubeaug.learning.data.records import AugmentedSamples, Demonstration
from tubeaug.learning.data.store import (
    DEMO_FIELDS,
    SAMPLE_FIELDS,
    DatasetWriter,
    StorageConfig,
    dataset_info,
    read_demonstrations,
    read_samples,
    write_dataset,
)
from tubeaug.learning.data.synthetic import fake_demonstration, fake_samples

torch.set_num_threads(1)


@pytest.fixture
def demo() -> Demonstration:
    return fake_demonstration(40, seed=3, image_size=16)


@pytest.fixture
def stored(tmp_path: Path, demo: Demonstration) -> Path:
    path = tmp_path / "data.h5"
    write_dataset(path, [demo, fake_demonstration(25, seed=4, image_size=16)],
                  [(fake_samples(demo, 5, seed=9), 0)], config={"S": 5, "note": "test"},
                  seeds=[3, 4, 9], storage=StorageConfig(chunk_rows=16))
    return path


def test_records_reject_inconsistent_input(demo: Demonstration) -> None:
    fields = {k: getattr(demo, k) for k in DEMO_FIELDS}
    with pytest.raises(ConfigError, match="demonstration.x_hat"):
        Demonstration(**{**fields, "x_hat": demo.x_hat[:-1]}, seed=1, domain="noise")
    with pytest.raises(ConfigError, match="demonstration.image.*uint8"):
        Demonstration(**fields, seed=1, domain="noise", image=demo.image.astype(float))
    with pytest.raises(ConfigError, match="demonstration.u.*NaN"):
        Demonstration(**{**fields, "u": np.full_like(demo.u, np.nan)}, seed=1, domain="noise")
    with pytest.raises(ConfigError, match="demonstration.domain"):
        Demonstration(**fields, seed=1, domain="")
    s = fake_samples(demo, 2, seed=0)
    with pytest.raises(ConfigError, match="samples.source_step"):
        AugmentedSamples(s.other, s.reference, s.u, s.x_target, s.source_step.astype(float))
    with pytest.raises(ConfigError, match="samples.reference"):
        AugmentedSamples(s.other, s.reference[:, :, :5], s.u, s.x_target, s.source_step)
    assert not demo.u.flags.writeable  # frozen record, frozen arrays


def test_round_trip_is_exact(stored: Path, demo: Demonstration) -> None:
    demos = read_demonstrations(stored)
    assert [len(d) for d in demos] == [40, 25]
    for name in (*DEMO_FIELDS, "image"):
        got, want = getattr(demos[0], name), getattr(demo, name)
        assert got.dtype == want.dtype and np.array_equal(got, want), name
    assert (demos[0].seed, demos[0].domain) == (3, "noise")
    (block,) = read_samples(stored)
    want = fake_samples(demo, 5, seed=9)
    for name in (*SAMPLE_FIELDS, "image"):
        assert np.array_equal(getattr(block, name), getattr(want, name)), name
    info = dataset_info(stored)
    assert info.config == {"S": 5, "note": "test"} and info.seeds == (3, 4, 9)
    assert set(info.versions) >= {"numpy", "torch", "h5py", "tubeaug"}
    assert info.samples[0].demo == 0 and info.demos[0].image_shape == (1, 16, 16)
    with h5py.File(stored, "r") as f:
        ds = f["demos/000000/image"]
        assert ds.compression == "lzf" and ds.chunks == (16, 1, 16, 16)


def test_state_only_demonstration_round_trip(tmp_path: Path) -> None:
    d = fake_demonstration(10, seed=1, images=False)
    path = write_dataset(tmp_path / "sa.h5", [d], storage=StorageConfig(compression="gzip"))
    (back,) = read_demonstrations(path)
    assert back.image is None and np.array_equal(back.x_bar, d.x_bar)


def test_append_keeps_earlier_groups_and_failed_write_changes_nothing(stored: Path) -> None:
    write_dataset(stored, [fake_demonstration(7, seed=5, image_size=16)], seeds=[5])
    assert [len(d) for d in read_demonstrations(stored)] == [40, 25, 7]
    before = stored.read_bytes()
    with pytest.raises(RuntimeError, match="crash"), DatasetWriter(stored) as w:
        w.add_demonstration(fake_demonstration(9, seed=6, image_size=16))
        raise RuntimeError("simulated crash mid-write")
    assert stored.read_bytes() == before
    assert not list(stored.parent.glob(".data.h5.tmp-*"))
    # a writer killed mid-write leaves its temporary file; the next writer removes it
    (stored.parent / ".data.h5.tmp-999999").write_bytes(b"half a file")
    write_dataset(stored, seeds=[7])
    assert not list(stored.parent.glob(".data.h5.tmp-*"))
    assert dataset_info(stored).seeds == (3, 4, 9, 5, 7)


_KILLED_WRITER = """
import sys, time
from pathlib import Path
from tubeaug.learning.data.store import DatasetWriter
from tubeaug.learning.data.synthetic import fake_demonstration
with DatasetWriter(sys.argv[1]) as w:
    w.add_demonstration(fake_demonstration(50, seed=8, image_size=16))
    w._file.flush()
    Path(sys.argv[2]).touch()
    time.sleep(60)
"""


def test_killed_writer_leaves_finished_groups_readable(stored: Path) -> None:
    before = stored.read_bytes()
    flag = stored.parent / "writing"
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(stored), str(flag)])
    try:
        deadline = time.monotonic() + 60
        while not flag.exists():
            assert proc.poll() is None and time.monotonic() < deadline, "writer did not start"
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert stored.read_bytes() == before
    assert [len(d) for d in read_demonstrations(stored)] == [40, 25]


def test_other_schema_version_is_refused(stored: Path) -> None:
    with h5py.File(stored, "a") as f:
        f.attrs["schema_version"] = 2
    for reader in (dataset_info, read_demonstrations, PolicyDataset):
        with pytest.raises(ConfigError, match="schema version 2") as err:
            reader(stored)
        assert str(stored) in str(err.value)
    with pytest.raises(ConfigError, match="schema version 2"):
        write_dataset(stored, [fake_demonstration(3, seed=0, image_size=16)])


def test_truncated_or_foreign_file_is_refused(stored: Path, tmp_path: Path) -> None:
    data = stored.read_bytes()
    stored.write_bytes(data[: len(data) // 2])
    for reader in (dataset_info, read_samples, PolicyDataset):
        with pytest.raises(ConfigError, match="truncated") as err:
            reader(stored)
        assert err.value.field == str(stored)
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all" * 10)
    with pytest.raises(ConfigError, match="truncated, corrupt"):
        PolicyDataset(junk)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(ConfigError, match="not a tubeaug dataset"):
        dataset_info(other)
    with pytest.raises(ConfigError, match="does not exist"):
        PolicyDataset(tmp_path / "missing.h5")


def test_lazy_reads_equal_in_memory_reads(stored: Path) -> None:
    lazy = PolicyDataset(stored, in_memory=False, cache_mb=0.01)  # tiny cache: evictions
    mem = PolicyDataset(stored, in_memory=True)
    assert len(lazy) == len(mem) == 40 + 25 + 200 and lazy.keys == mem.keys
    order = np.random.default_rng(0).permutation(len(lazy))
    for lo in range(0, len(order), 37):
        a, b = lazy[order[lo:lo + 37]], mem[order[lo:lo + 37]]
        for k in a:
            assert torch.equal(a[k], b[k]), k
    row = lazy[41]  # second demonstration, step 1
    d2 = read_demonstrations(stored)[1]
    assert torch.equal(row["image"], torch.from_numpy(d2.image[1].copy()))
    assert torch.equal(row["state"], torch.from_numpy(d2.x_hat[1].astype(np.float32)))
    assert row["reference"].dtype == torch.float32 and row["image"].dtype == torch.uint8


def test_dataloader_workers_open_their_own_files(stored: Path) -> None:
    ds = PolicyDataset(stored, in_memory=False)
    ds[0]  # the parent process holds a handle now
    batches = [np.arange(i, min(i + 50, len(ds))) for i in range(0, len(ds), 50)]
    loader = DataLoader(ds, batch_size=None, sampler=batches, num_workers=1)
    got = torch.cat([b["u"] for b in loader])
    assert torch.equal(got, ds[np.arange(len(ds))]["u"])


def test_groups_statistics_and_blocks(stored: Path) -> None:
    ds = PolicyDataset(stored, images=False)
    assert ds.keys == ("other", "reference", "u", "state")
    g = ds.group_ids()
    # step t of demonstration 0 and the 5 samples drawn around it share one group
    assert len(np.unique(g)) == 40 + 25
    assert np.all(g[65:70] == g[0]) and np.all(g[70:75] == g[1])
    stats = ds.statistics()
    u = ds[np.arange(len(ds))]["u"].numpy().astype(np.float64)
    assert np.allclose(stats.u_mean, u.mean(0), atol=1e-9)
    assert np.allclose(stats.u_std, u.std(0), atol=1e-9)
    ref = ds[np.arange(len(ds))]["reference"].numpy().reshape(-1, 8).astype(np.float64)
    assert np.allclose(stats.reference_std, ref.std(0), rtol=1e-9)
    blocks = ds.block_ids()
    assert blocks[0] == blocks[15] != blocks[16]  # 16 rows per chunk


def test_mixed_image_and_state_only_groups(tmp_path: Path) -> None:
    path = write_dataset(tmp_path / "mix.h5", [fake_demonstration(5, 0, image_size=16),
                                               fake_demonstration(5, 1, images=False)])
    assert not PolicyDataset(path).has_image
    with pytest.raises(ConfigError, match="images were requested"):
        PolicyDataset(path, images=True)
