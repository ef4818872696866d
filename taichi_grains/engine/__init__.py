"""The Taichi engine. This is the only part of taichi_grains that imports Taichi."""

from .backend import init, is_initialized
from .batch import STATUS_MESSAGES, BatchEngine

__all__ = ["init", "is_initialized", "BatchEngine", "STATUS_MESSAGES"]
