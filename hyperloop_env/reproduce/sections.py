"""The report's sections in the paper's order: :data:`SECTIONS` and its controlled part :data:`CONTROLLED_SECTIONS`."""

from __future__ import annotations

from hyperloop_env.reproduce.base import Section
from hyperloop_env.reproduce.controlled import SECTION_CONTROLLED_PSD, SECTION_CONTROLLED_STEPS
from hyperloop_env.reproduce.levitation import SECTION_LEVITATION
from hyperloop_env.reproduce.passive import SECTION_PASSIVE_LINEAR, SECTION_PASSIVE_STEPS
from hyperloop_env.reproduce.pod import (
    SECTION_CONTROLLED_COMBINED_SINES,
    SECTION_CONTROLLED_POD_BUMP,
    SECTION_POD_BUMP,
)
from hyperloop_env.reproduce.quarter import (
    SECTION_CONTROLLED_QUARTER_BUMP,
    SECTION_CONTROLLED_WHITE_NOISE,
    SECTION_QUARTER_BUMP,
)
from hyperloop_env.reproduce.uncertainty import SECTION_CONTROLLED_UNCERTAINTY, SECTION_UNCERTAINTY

__all__ = ["SECTIONS", "CONTROLLED_SECTIONS"]


CONTROLLED_SECTIONS: list[Section] = [
    SECTION_CONTROLLED_STEPS,
    SECTION_CONTROLLED_UNCERTAINTY,
    SECTION_CONTROLLED_PSD,
    SECTION_CONTROLLED_QUARTER_BUMP,
    SECTION_CONTROLLED_WHITE_NOISE,
    SECTION_CONTROLLED_POD_BUMP,
    SECTION_CONTROLLED_COMBINED_SINES,
]
"""The controlled results (paper section 3, Fig. 14-16, and section 4, Fig. 17-21)."""


SECTIONS: list[Section] = [
    SECTION_LEVITATION,
    SECTION_PASSIVE_LINEAR,
    SECTION_PASSIVE_STEPS,
    SECTION_UNCERTAINTY,
    SECTION_QUARTER_BUMP,
    SECTION_POD_BUMP,
    *CONTROLLED_SECTIONS,
]
"""The report's sections, in order. Extend by appending (see :mod:`hyperloop_env.reproduce`)."""
