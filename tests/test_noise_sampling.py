"""Samples on the way to the Allan streams: resampling, even-step check, row counting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imukit.io import iter_chunks
from imukit.noise.sampling import (
    ReaderProgress,
    check_even,
    count_rows,
    lines_after,
    resample_even,
)


@settings(max_examples=50, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(5, 300),
    cuts=st.lists(st.integers(1, 299), max_size=6),
)
def test_resampling_is_exact_on_lines_and_independent_of_chunking(
    seed: int, n: int, cuts: list[int]
) -> None:
    rng = np.random.default_rng(seed)
    rate = 100.0
    # jittered, increasing times; a linear signal, which linear interpolation reproduces
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, n - 1) / rate]))
    v = np.column_stack([3.0 * t - 1.0, -0.5 * t])
    edges = sorted({c for c in cuts if c < n})
    chunks = [(t[a:b], v[a:b]) for a, b in zip([0, *edges], [*edges, n], strict=True)]
    out = np.vstack([o for _, o in resample_even(iter(chunks), rate)])
    whole = np.vstack([o for _, o in resample_even(iter([(t, v)]), rate)])
    grid = np.arange(len(whole)) / rate
    assert len(whole) == int(np.floor(t[-1] * rate + 1e-9)) + 1
    # one rounding per interpolation of values of order 3 t
    np.testing.assert_allclose(whole, np.column_stack([3.0 * grid - 1.0, -0.5 * grid]), atol=1e-12)
    np.testing.assert_allclose(out, whole, atol=1e-12)


def test_check_even_names_the_row_of_the_bad_step() -> None:
    t = np.arange(10) / 100.0
    check_even(t, None, 0.01, 0)
    t[6:] += 0.003
    with pytest.raises(ValueError, match=r"before data row 7 is 0\.013 s"):
        check_even(t, None, 0.01, 0)
    # in a later chunk the row counts the samples before it
    with pytest.raises(ValueError, match="before data row 107"):
        check_even(t, -0.01, 0.01, 100)


def test_count_rows_of_a_text_file_is_exact(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    n = 2500
    rows = "\n".join(f"{k / 100:.2f},0.001,0.002,0.003" for k in range(n))
    p.write_text("t,gx,gy,gz\n" + rows)  # no newline after the last line
    assert lines_after(p, 0) == n + 1
    progress = ReaderProgress()
    chunks = iter_chunks(p, chunk_rows=300, progress=progress, require_imu=False)
    first = next(chunks)
    rows_, ahead = count_rows(first, chunks, progress)
    assert rows_ == n and ahead == []
    assert len(first) + sum(len(c) for c in chunks) == n
