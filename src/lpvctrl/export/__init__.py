"""Code generation of on-line control laws that need no optimization."""

from .c import export_gain_schedule, export_type1, type1_reference_step

__all__ = ["export_gain_schedule", "export_type1", "type1_reference_step"]
