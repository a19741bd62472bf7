"""End states tied to what was run: a continuation continues only the arrays bha wrote, of a state
a run can leave, on the phases its design rows give; anything else is refused by name and its
members start over, to the bits of a run from the start.

What these protect: arrays edited inside an ``end_states/*.npz`` whose zip was rewritten with
valid checksums (the document untouched) are refused by the document's digest; a consistent
rewrite (digest recomputed) of an impossible state (a clock past the earlier horizon, a member
beyond the wall that had not failed) is refused by the state checks; and a document whose phases
are not the design's is refused by the phase digest, which compares the phases rebuilt from the
design with the digest of those the saved run used (rebuilt phases compared with themselves
could not fail).
"""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest

from pipeline.model.kernel import adaptive as A
from pipeline.store.end_states import ARRAY_NAMES, DIGEST_KEY, content_digest
from tests.store.test_continuation_study import _edit, _results, _run

STUDY = "configs/study-tiny.yaml"


def _rewrite(path, change_lanes=None, change_document=None, keep_digest=True):
    """Rewrite an end-state file as a valid zip: its lanes changed by ``change_lanes`` (in place),
    its document by ``change_document``; the digest kept as it was (``keep_digest``) or recomputed."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    document = json.loads(bytes(arrays.pop("document")).decode())
    groups = [{name: arrays[f"g{k}_{name}"] for name in ARRAY_NAMES} for k in range(len(document["groups"]))]
    if change_lanes is not None:
        change_lanes(groups[0]["lanes"])
    if change_document is not None:
        change_document(document)
    if not keep_digest:
        document[DIGEST_KEY] = content_digest(document, groups)
    for k, group in enumerate(groups):
        for name in ARRAY_NAMES:
            arrays[f"g{k}_{name}"] = group[name]
    arrays["document"] = np.frombuffer(json.dumps(document).encode(), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    path.write_bytes(buffer.getvalue())


def _first_state(root):
    return sorted((root / "data" / "tiny" / "end_states").glob("states-*.npz"))[0]


def _nudge_position(lanes):
    lanes[A.A_X, 0] += 1e-6  # 1 um: a state no run of this design left


def _clock_past_horizon(lanes):
    lanes[A.A_T, 0] = 99.0


def _beyond_the_wall(lanes):
    lanes[A.A_X, 0] = 0.05  # 5 cm from the centre: far beyond any clearance, yet not failed


def _other_phases(document):
    document["groups"][0]["phase_digest"] = "0" * 32


CASES = {
    "an edited state, the zip's checksums valid": (dict(change_lanes=_nudge_position),
                                                  "holds a document or arrays that do not match its digest"),
    "an edited document, the zip's checksums valid": (dict(change_document=_other_phases),
                                                     "holds a document or arrays that do not match its digest"),
    "a clock past the earlier horizon, digest recomputed": (
        dict(change_lanes=_clock_past_horizon, keep_digest=False), "member 0's clock at 99 s"),
    "a member beyond the wall, digest recomputed": (
        dict(change_lanes=_beyond_the_wall, keep_digest=False), "beyond the wall without having failed"),
}


@pytest.mark.parametrize("label", list(CASES))
def test_a_tampered_end_state_is_refused_by_name_and_its_members_start_over(first_half, capsys, reference, label):
    change, reason = CASES[label]
    tampered = _first_state(first_half)
    _rewrite(tampered, **change)
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    assert f"removing data/tiny/end_states/{tampered.name}: " in out and reason in out, out
    assert "realizations continue from their end states" in out  # the others still continue
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)


def test_end_states_of_other_phases_are_not_continued(first_half, capsys, reference):
    tampered = _first_state(first_half)
    _rewrite(tampered, change_document=_other_phases, keep_digest=False)  # consistent: only the phases tell
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    expected = f"not continuing data/tiny/end_states/{tampered.name}: its members were run on other collision phases"
    assert expected in out, out
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)


def test_an_untouched_file_passes_every_check(first_half, capsys, reference):
    # the checks refuse only what they should: rewritten unchanged, every member continues
    _rewrite(_first_state(first_half))
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    assert "removing data/tiny/end_states" not in out and "not continuing" not in out, out
    assert f"{len(reference)} realizations continue from their end states at 2 s to 3 s" in out, out
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)


def _raw(path):
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    return json.loads(bytes(arrays.pop("document")).decode()), arrays


@pytest.mark.parametrize("swapped_arrays, reason", [
    (("lanes",), "the saved lanes of 16 of 16 members hold other parameters than the design gives them"),
    (("lanes", "segments", "trajectories"), "the saved trajectories have shape"),
])
def test_end_states_of_other_members_are_not_continued(first_half, capsys, reference, swapped_arrays, reason):
    """Another part's arrays under this part's document, with its phase digests and a recomputed
    digest (as two candidates' files swapped would look where they share their collision phases):
    the parameter rows the saved lanes carry tell, or the arrays' shapes, and the members start
    over (a shape was an internal error before)."""
    files = sorted((first_half / "data" / "tiny" / "end_states").glob("states-*.npz"))
    target, target_arrays = _raw(files[0])
    donor_path = next(p for p in files[1:] if all(
        _raw(p)[1][f"g{k}_lanes"].shape == target_arrays[f"g{k}_lanes"].shape for k in range(len(target["groups"])))
        and len(_raw(p)[0]["groups"]) == len(target["groups"]))
    _, donor_arrays = _raw(donor_path)
    swapped = {name: (donor_arrays[name] if name.split("_", 1)[1] in swapped_arrays else array)
               for name, array in target_arrays.items()}
    groups = [{name: swapped[f"g{k}_{name}"] for name in ARRAY_NAMES} for k in range(len(target["groups"]))]
    target[DIGEST_KEY] = content_digest(target, groups)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **swapped, document=np.frombuffer(json.dumps(target).encode(), dtype=np.uint8))
    files[0].write_bytes(buffer.getvalue())
    _edit(STUDY, t_end=3.0, sub_windows=12)
    out = _run(capsys)
    assert f"not continuing data/tiny/end_states/{files[0].name}: {reason}" in out, out
    pd.testing.assert_frame_equal(_results(first_half), reference, check_exact=True)
