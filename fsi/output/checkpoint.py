"""Checkpoints: one ``.npz`` per rank, written atomically (fsi.output.atomic: temporary
file, fsync, ``os.replace``), so that a run killed at any instant, even by SIGKILL,
leaves either the previous complete checkpoint or the new complete one.

Each file is atomic, the set of ranks' files is not: a kill while the ranks write leaves
some ranks' files at the new step and others' at the one before.  So each rank keeps its
previous generation too (``rankNNNN.prev.npz``, a hard link to the file being replaced,
made before the new one is written): every rank then holds the step of the last
checkpoint that all ranks completed, and ``--resume`` takes the newest step that every
rank holds (:func:`steps`, :func:`common_step`; ``read(..., step)``).

A checkpoint holds the loop's own counters (time, step, next output and frame
times, the probes.csv size at that moment) and each solver's ``get_state()``
under a prefix (``fluid/``, ``structure/``, ``coupling/``).  Rank 0's file also
records the run folder it belongs to (:func:`folder_record`): a hash of
``case.toml`` and a CRC of the bytes of probes.csv and energy.csv up to the
checkpoint, which ``--resume`` checks (:func:`check_folder`) before any work.

Reading never ends in a traceback: a file that cannot be read (truncated,
damaged, not a checkpoint) or that lacks a field the run asks for raises
:class:`fsi.errors.CaseError` naming the file (``fsi.run``: one line, exit 2).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import zlib
from contextlib import contextmanager

import numpy as np

from fsi.errors import CaseError, RunFailure
from fsi.output.atomic import write_atomic

DIRNAME = "checkpoint"
CSV_FILES = ("probes.csv", "energy.csv")     # the files whose rows a checkpoint records


def _path(outdir: str, rank: int, previous: bool = False) -> str:
    return os.path.join(outdir, DIRNAME, f"rank{rank:04d}{'.prev' if previous else ''}.npz")


def _rerun(outdir: str) -> str:
    return f"rerun it: python -m fsi.run {os.path.join(outdir, 'case.toml')} --out {outdir} --overwrite"


def case_hash(outdir: str) -> str | None:
    """sha256 of the run folder's ``case.toml`` (its bytes), None if it has none."""
    try:
        with open(os.path.join(outdir, "case.toml"), "rb") as fh:
            return hashlib.sha256(fh.read()).hexdigest()
    except OSError:
        return None


def _crc(path: str, nbytes: int) -> int | None:
    """CRC-32 of the first ``nbytes`` bytes of ``path``; None if it is shorter or unreadable."""
    crc, left = 0, nbytes
    try:
        with open(path, "rb") as fh:
            while left > 0:
                chunk = fh.read(min(left, 1 << 20))
                if not chunk:
                    return None
                crc = zlib.crc32(chunk, crc)
                left -= len(chunk)
    except OSError:
        return None
    return crc


def folder_record(outdir: str, csv_bytes) -> dict:
    """What a checkpoint records of its run folder: the case's hash and, for each of
    :data:`CSV_FILES`, the byte count and CRC of its rows up to this checkpoint."""
    rec = {"case_sha256": case_hash(outdir), "csv": {}}
    for name, n in zip(CSV_FILES, csv_bytes or ()):
        if n:
            rec["csv"][name] = [int(n), _crc(os.path.join(outdir, name), int(n))]
    return rec


def write(outdir: str, rank: int, meta: dict, parts: dict[str, dict]) -> None:
    """Write this rank's checkpoint.  A write that fails (disk full, a read-only folder)
    removes its temporary file, keeps the previous checkpoint and raises
    :class:`RunFailure` naming the file."""
    final = _path(outdir, rank)
    try:
        os.makedirs(os.path.join(outdir, DIRNAME), exist_ok=True)
        if rank == 0:
            meta = {**meta, "folder": folder_record(outdir, meta.get("probes_bytes"))}
        arrays = {"__meta__": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
        for prefix, state in parts.items():
            for k, v in (state or {}).items():
                arrays[f"{prefix}/{k}"] = np.asarray(v)
        _keep_previous(final, _path(outdir, rank, previous=True))
        write_atomic(final, lambda fh: np.savez(fh, **arrays), binary=True)
    except OSError as err:
        raise RunFailure(f"cannot write the checkpoint {final}: {err.strerror or err} "
                         "(the previous checkpoint is kept)") from None


def _keep_previous(final: str, prev: str) -> None:
    """Make ``prev`` the file ``final`` is now (a hard link, or a copy where links are not
    allowed), atomically: a kill leaves ``prev`` as it was or as ``final``."""
    if not os.path.isfile(final):
        return
    tmp = prev + ".tmp"
    try:
        os.remove(tmp)
    except FileNotFoundError:
        pass
    try:
        os.link(final, tmp)
    except OSError:
        shutil.copyfile(final, tmp)
    os.replace(tmp, prev)


def exists(outdir: str, rank: int = 0) -> bool:
    return os.path.isfile(_path(outdir, rank))


class MissingField(CaseError, KeyError):
    """A checkpoint without a field the run reads (a ``KeyError`` that ``fsi.run`` reports
    as one line naming the file and the field)."""

    def __str__(self) -> str:
        return self.args[0]


class _Fields(dict):
    """The fields of one part of a checkpoint: a missing one raises :class:`MissingField`."""

    def __init__(self, path: str, outdir: str, prefix: str):
        super().__init__()
        self.path, self.outdir, self.prefix = path, outdir, prefix

    def __missing__(self, key):
        raise MissingField("--resume", self.outdir, "a checkpoint with every field the run reads",
                           f"{self.path} has no field {self.prefix}{key}; {_rerun(self.outdir)}")


@contextmanager
def _opened(path: str, outdir: str):
    """The checkpoint file ``path`` open (numpy's NpzFile); a missing file, or one that cannot
    be read (truncated, damaged, not a checkpoint), raises :class:`CaseError` naming it."""
    try:
        with np.load(path, allow_pickle=False) as z:
            yield z
    except FileNotFoundError:
        raise CaseError("--resume", outdir, "a checkpoint on every rank", f"{path} is missing") from None
    except Exception as err:             # a truncated or damaged file: zipfile, zlib, numpy, json errors
        raise CaseError("--resume", outdir, "a readable checkpoint",
                        f"{path} is damaged ({type(err).__name__}: {err}); {_rerun(outdir)}") from None


def _meta(z) -> dict:
    meta = json.loads(bytes(z["__meta__"]).decode())
    if not isinstance(meta, dict):
        raise ValueError("its __meta__ is not a table")
    return meta


def _meta_step(path: str, outdir: str) -> int:
    """The step a checkpoint file was written at (its ``__meta__`` only)."""
    with _opened(path, outdir) as z:
        return int(_meta(z)["steps"])


def steps(outdir: str, rank: int) -> dict[int, str]:
    """{step: file} of this rank's checkpoints: the last one and, if kept, the one before.
    A missing last file or a damaged one raises :class:`CaseError` naming it."""
    held = {}
    prev = _path(outdir, rank, previous=True)
    if os.path.isfile(prev):
        held[_meta_step(prev, outdir)] = prev
    final = _path(outdir, rank)
    held[_meta_step(final, outdir)] = final
    return held


def common_step(held: list) -> int | None:
    """The newest step that every rank's checkpoints hold (``held``: each rank's steps),
    None when there is none."""
    common = set(held[0]).intersection(*held[1:])
    return max(common) if common else None


def read(outdir: str, rank: int, step: int | None = None) -> tuple[dict, dict[str, dict]]:
    """(meta, parts) of this rank's checkpoint (the last one, or the one of ``step``), every
    array read (and its CRC checked)."""
    path = _path(outdir, rank)
    if step is not None:
        held = steps(outdir, rank)
        if step not in held:
            raise CaseError("--resume", outdir, f"a checkpoint of step {step} on every rank",
                            f"rank {rank} holds steps {sorted(held)}; {_rerun(outdir)}")
        path = held[step]
    with _opened(path, outdir) as z:
        meta = _Fields(path, outdir, "__meta__.")
        meta.update(_meta(z))
        parts = _Fields(path, outdir, "")
        for k in z.files:
            if k == "__meta__":
                continue
            prefix, name = k.split("/", 1)
            arr = z[k]
            if prefix not in parts:
                parts[prefix] = _Fields(path, outdir, prefix + "/")
            parts[prefix][name] = arr.item() if arr.ndim == 0 else arr
    return meta, parts


def check_folder(outdir: str, meta: dict) -> None:
    """The run folder is the one the checkpoint was written in: case.toml unchanged and
    probes.csv / energy.csv holding (at least) the rows up to the checkpoint, unchanged.
    Rank 0's checkpoint only; checkpoints written before this record existed pass."""
    rec = meta.get("folder")
    if not isinstance(rec, dict):
        return
    when = f"at t = {meta.get('t', 0.0):.6g} s"
    want = rec.get("case_sha256")
    if want is not None and case_hash(outdir) != want:
        raise CaseError("--resume", outdir, "the run folder's case.toml as the run was started",
                        f"case.toml was changed after the checkpoint {when}: restore it, or "
                        f"{_rerun(outdir)}")
    for name, (n, crc) in (rec.get("csv") or {}).items():
        path = os.path.join(outdir, name)
        if not os.path.isfile(path):
            raise CaseError("--resume", outdir, f"a run folder with its {name}",
                            f"{path} is missing: its rows up to the checkpoint {when} would be lost; "
                            f"{_rerun(outdir)}")
        size = os.path.getsize(path)
        if size < n:
            raise CaseError("--resume", outdir, f"a {name} that holds the rows up to the checkpoint",
                            f"{path} has {size} bytes, the checkpoint {when} recorded {n}; {_rerun(outdir)}")
        if crc is not None and _crc(path, n) != crc:
            raise CaseError("--resume", outdir, f"a {name} whose rows up to the checkpoint are unchanged",
                            f"the first {n} bytes of {path} differ from those the checkpoint {when} "
                            f"recorded; {_rerun(outdir)}")
