"""engine/source_positions.py: the cheaper "where in the source" messages of Taichi's kernel
transform say what Taichi's own say (Taichi's original builder is the reference)."""

from __future__ import annotations

import taichi as ti
from conftest import D, gas_config
from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

import taichi_grains as tg
from taichi_grains.engine import source_positions


def test_every_node_of_an_engine_gets_taichis_message(monkeypatch):
    tg.init()
    assert source_positions.install()  # tg.init installs it
    assert ASTTransformerContext.get_pos_info is source_positions.position_message
    original = source_positions.taichi_position_message
    compared = []

    def both(ctx, node):
        ours = source_positions.position_message(ctx, node)
        compared.append((ours, original(ctx, node), ctx.src, node))
        return ours

    monkeypatch.setattr(ASTTransformerContext, "get_pos_info", both)
    # A geometry no other test uses, so a new engine whose kernels are all transformed (the
    # other engines of this worker are kept).
    tg.simulate(gas_config(n_particles=3, width=19 * D, duration=1e-4))
    assert len(compared) > 1000
    wrapped = 0
    for ours, theirs, src, node in compared:
        lines = src[node.lineno - 1:node.end_lineno]
        if max(len(line) for line in lines) <= 80:
            assert ours == theirs, (ours, theirs)
        else:  # Taichi re-wraps lines longer than 80 columns; ours keeps each line whole
            wrapped += 1
            assert ours.split("\n", 1)[0] == theirs.split("\n", 1)[0]
            assert src[node.lineno - 1].rstrip() in ours
    assert wrapped < len(compared)


def test_a_compile_error_still_names_the_file_line_and_code():
    tg.init()

    @ti.kernel
    def broken():  # (no annotations: this file's are strings, from __future__)
        a = 1
        a += name_that_is_not_defined  # noqa: F821

    try:
        broken()
    except Exception as error:  # Taichi's TaichiNameError
        text = str(error)
    else:  # pragma: no cover
        raise AssertionError("the kernel compiled")
    assert f'File "{__file__}"' in text and "in broken:" in text
    assert "a += name_that_is_not_defined" in text
    assert "^" * len("name_that_is_not_defined") in text
