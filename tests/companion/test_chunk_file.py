"""ChunkFile: rows in, the same rows out, a chunk at a time, whatever the pieces they came in."""

import numpy as np
import pytest

from companion.chunk_file import ChunkFile


@pytest.mark.parametrize("chunk_rows", [1, 5, 64, 1000])
def test_rows_appended_in_any_pieces_read_back_the_same(chunk_rows):
    rng = np.random.default_rng(2)
    rows = rng.normal(size=(333, 4))
    f = ChunkFile(4, chunk_rows)
    lo = 0
    for size in (0, 1, 7, 100, 25):              # blocks, then single rows
        f.append(rows[lo:lo + size])
        lo += size
    for r in rows[lo:]:
        f.next_row()[:] = r
    assert len(f) == 333 and f.n_chunks == -(-333 // chunk_rows)
    back = np.concatenate([c.T for c in f.chunks()])
    assert np.array_equal(back, rows)
    assert np.array_equal(np.concatenate(list(f.chunks(1, 3)), axis=1).T, rows[:, 1:3])
    with pytest.raises(IndexError):
        f.read(f.n_chunks + 1)
    f.close()
    assert len(f) == 0


def test_a_chunk_read_is_a_copy_the_log_does_not_see_changed():
    f = ChunkFile(2, 3)
    f.append(np.arange(14.0).reshape(7, 2))
    a = f.read(0)
    a[:] = -1.0
    b = f.read(2)
    b[:] = -1.0
    assert np.array_equal(f.read(0), [[0.0, 2.0, 4.0], [1.0, 3.0, 5.0]])
    assert np.array_equal(f.read(2), [[12.0], [13.0]])
