"""The Taichi engine. This is the only part of taichi_grains that imports Taichi."""

from .backend import init, is_initialized
from .batch import BatchEngine, STATUS_MESSAGES

__all__ = ["init", "is_initialized", "BatchEngine", "STATUS_MESSAGES"]
