"""Cheaper source positions for Taichi's kernel transform (a start-up cost, not the physics).

Taichi 1.7 attaches to every node of every kernel and ``@ti.func`` it transforms a "where in
the source" message (file, line, the code and a ``^^^`` marker under it), built eagerly with
``textwrap.TextWrapper`` whether or not an error is ever reported. The transform runs again for
every new engine (each geometry, rough or smooth, precision), even when the compiled kernels come
from the offline cache, and that text wrapping was 1.2 s of the 3 s an engine took to prepare
(measured 2026-12-20, cProfile; docs/performance.md, trap 13).

``install()`` replaces the message builder with one that writes the same lines without
re-wrapping them at 80 columns: the same file, line, function, code and marker, one line of
code per source line. Compiled kernels and trajectories are unchanged (the message is only
read when Taichi reports an error). If Taichi's internals differ from 1.7's, nothing is
replaced and the transform stays Taichi's own.
"""

from __future__ import annotations

from sys import version_info

_installed = False
# Taichi's own message builder, kept by install() (the tests compare against it).
taichi_position_message = None


def _marker_lines(src: list[str], node, indent: int) -> str:
    """The code line(s) of ``node`` with a ``^`` marker under the part it spans."""
    col = indent + node.col_offset
    end_col = indent + node.end_col_offset
    if node.lineno == node.end_lineno:
        code = src[node.lineno - 1]
        return f"{code.rstrip()}\n{' ' * col}{'^' * (end_col - col)}\n"
    # A compound statement is marked down to the line before its body, like Taichi's own.
    end = node.end_lineno
    if node.__class__.__name__ in ("For", "While", "FunctionDef", "If"):
        end = max(node.body[0].lineno - 1, node.lineno)
    out = []
    for i in range(node.lineno - 1, end):
        code = src[i].rstrip()
        first = len(code) - len(code.lstrip())
        if i == node.lineno - 1:
            hint = " " * col + "^" * (len(code) - col)
        elif i == node.end_lineno - 1:
            hint = " " * first + "^" * (end_col - first)
        else:
            hint = " " * first + "^" * (len(code) - first)
        out.append(f"{code}\n{hint.rstrip()}\n")
    return "".join(out)


def position_message(ctx, node) -> str:
    """What Taichi's ``ASTTransformerContext.get_pos_info`` returns, without the re-wrapping."""
    head = (f'File "{ctx.file}", line {node.lineno + ctx.lineno_offset}, in '
            f"{ctx.func.func.__name__}:\n")
    return head + _marker_lines(ctx.src, node, ctx.indent)


def install() -> bool:
    """Use ``position_message`` in Taichi's transform; returns whether it is in use."""
    global _installed, taichi_position_message
    if _installed:
        return True
    try:
        from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext
    except ImportError:  # another Taichi layout: keep its own
        return False
    if version_info < (3, 8) or not callable(getattr(ASTTransformerContext, "get_pos_info",
                                                     None)):
        return False
    taichi_position_message = ASTTransformerContext.get_pos_info
    ASTTransformerContext.get_pos_info = position_message
    _installed = True
    return True
