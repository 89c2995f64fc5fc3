"""Code generation of on-line control laws that need no optimization."""

from .c import (
           GainScheduleLaw,
           Type1Law,
           export_gain_schedule,
           export_law,
           export_type1,
           type1_law,
           type1_reference_step,
)

__all__ = ["GainScheduleLaw", "Type1Law", "export_gain_schedule", "export_law", "export_type1",
           "type1_law", "type1_reference_step"]
