"""The env card's tables, built from the code that defines what they describe.

The registered tasks (:func:`~rcdpr_env.envs.scenes.task_names`, each scene's
``summary``), the observation layout
(:data:`~rcdpr_env.envs.observations.OBSERVATION_FIELDS`), the reward terms
(:data:`~rcdpr_env.envs.rewards.TERMS`) and the termination reasons
(:data:`~rcdpr_env.envs.terminations.TERMINATION_REASONS`), each with the description
kept beside its definition, become the tables of ``CableTransportEnv``'s docstring
(:func:`fill_card` replaces the ``{observation_table}``-style markers), so the card
cannot fall behind the code.
"""

from __future__ import annotations

from collections.abc import Sequence

from rcdpr_env.envs.observations import OBSERVATION_DOCS, OBSERVATION_FIELDS
from rcdpr_env.envs.rewards import TERM_DOCS, TERMS
from rcdpr_env.envs.scenes import task_names, task_spec
from rcdpr_env.envs.terminations import REASON_DOCS, TERMINATION_REASONS

INDENT = "    "


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table, columns padded to their widest cell, indented for a docstring."""
    widths = [max(len(str(row[c])) for row in [header, *rows]) for c in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        padded = (f" {str(cell).ljust(width)} " for cell, width in zip(cells, widths, strict=True))
        return f"{INDENT}|" + "|".join(padded) + "|"

    rule = f"{INDENT}|" + "|".join("-" * (width + 2) for width in widths) + "|"
    return "\n".join([line(header), rule, *(line(row) for row in rows)])


def task_list() -> str:
    """One bullet per registered task: its name and its scene's summary, wrapped."""
    lines = []
    for name in task_names():
        words = f"* ``{name}``: {task_spec(name).scene.summary}".split()
        line = INDENT
        for word in words:
            if len(line) + len(word) + 1 > 88 and line.strip():
                lines.append(line.rstrip())
                line = INDENT + "  "
            line += word + " "
        lines.append(line.rstrip())
    return "\n".join(lines)


def observation_table() -> str:
    """One row per part of an agent's observation: slice, size, content."""
    rows, start = [], 0
    for name, size in OBSERVATION_FIELDS:
        rows.append((f"{start}:{start + size}", str(size), OBSERVATION_DOCS[name]))
        start += size
    rows.append((f"{start}:{start}+3k", "3k", OBSERVATION_DOCS["neighbours"]))
    return markdown_table(("slice", "size", "content"), rows)


def reward_table() -> str:
    """One row per reward term, in :data:`TERMS` order."""
    rows = [(term, TERM_DOCS[term]) for term in TERMS]
    return markdown_table(("term", "unweighted value (per env step)"), rows)


def termination_table() -> str:
    """One row per termination reason, in the order of their codes."""
    rows = [(reason, REASON_DOCS[reason]) for reason in TERMINATION_REASONS]
    return markdown_table(("reason", "condition"), rows)


def fill_card(doc: str) -> str:
    """``doc`` with its table markers replaced by the tables."""
    for marker, table in (
        ("{task_list}", task_list()),
        ("{observation_table}", observation_table()),
        ("{reward_table}", reward_table()),
        ("{termination_table}", termination_table()),
    ):
        if f"{INDENT}{marker}" not in doc:
            raise ValueError(f"the env card has no {marker} marker")
        doc = doc.replace(f"{INDENT}{marker}", table)
    return doc
