"""The paper's printed results, Tables 2 and 3: the project's one copy of them.

Liang et al., Electronics 2023, 12, 699, Section 4.2: the RMS and maximum of e_x, e_y and e_r
of the three controllers on the S path (42) and the figure-eight (43), as printed. The paper
gives no units; e_x and e_y are metres, e_r is read as a speed (docs/model.md §9.3). Every
table that shows them is made from here: ``ssmr paper``, the batch's ``results.md``
(``ssmr_mj.batch.paper_table``) and docs/model.md §9.4 (``python -m ssmr_mj.docs_tables``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ssmr_mj.task.metrics import PAPER_METRIC_KEYS

PAPER_CONTROLLERS = (
    ("kinematic_pid", "kinematics"),
    ("dynamic_arc", "dynamics"),
    ("coordinated_arc", "proposed"),
)
"""(registry name of our implementation, the paper's row label), in the paper's row order."""


@dataclass(frozen=True)
class PaperTable:
    """One of the paper's two result tables.

    Attributes:
        number: the table's number in the paper (2 or 3).
        path: our trajectory kind of its path (``ssmr_mj.task.trajectories``).
        caption: the path as the paper names it, with its equation number.
        figures: the paper's figures of that path: (paths, errors).
        rows: the paper's row label -> its six values, in ``PAPER_METRIC_KEYS`` order.
    """

    number: int
    path: str
    caption: str
    figures: tuple[int, int]
    rows: dict[str, tuple[float, float, float, float, float, float]]

    def values(self, label: str) -> dict[str, float]:
        """Returns row ``label``'s values by metric key (``e_x_rms`` ...)."""
        return dict(zip(PAPER_METRIC_KEYS, self.rows[label], strict=True))


PAPER_TABLES = (
    PaperTable(
        number=2,
        path="s",
        caption="S type (42)",
        figures=(7, 8),
        rows={
            "kinematics": (3.21e-4, 3.81e-4, 2.46e-4, 2.76e-4, 2.22e-4, 2.77e-4),
            "dynamics": (2.53e-4, 2.71e-4, 1.82e-4, 2.12e-4, 1.56e-4, 2.21e-4),
            "proposed": (1.47e-4, 1.52e-4, 1.41e-4, 1.88e-4, 1.21e-4, 1.57e-4),
        },
    ),
    PaperTable(
        number=3,
        path="figure8",
        caption="figure-eight (43)",
        figures=(9, 10),
        rows={
            "kinematics": (3.71e-3, 4.31e-3, 2.96e-3, 3.26e-3, 2.72e-3, 3.27e-3),
            "dynamics": (2.93e-3, 3.22e-3, 2.32e-3, 2.62e-3, 2.06e-3, 2.61e-3),
            "proposed": (1.87e-3, 1.92e-3, 1.81e-3, 2.28e-3, 1.61e-3, 2.07e-3),
        },
    ),
)
"""Tables 2 and 3 as printed."""


def paper_table(path: str) -> PaperTable | None:
    """Returns the paper's table of trajectory kind ``path``, or None if it has none."""
    return next((t for t in PAPER_TABLES if t.path == path), None)


def paper_label(controller: str) -> str | None:
    """Returns the paper's row label of our controller ``controller``, or None."""
    return dict(PAPER_CONTROLLERS).get(controller)


def markdown_table() -> str:
    """Returns both tables as one Markdown table (docs/model.md §9.4)."""
    short = {"s": "S", "figure8": "8"}
    header = ["path: controller", "e_x rms", "e_x max", "e_y rms", "e_y max", "e_r rms", "e_r max"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for table in PAPER_TABLES:
        for label, values in table.rows.items():
            cells = [f"{short.get(table.path, table.path)}: {label}", *map(_number, values)]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _number(value: float) -> str:
    """``3.21e-4`` as the paper prints it (three digits, a short exponent)."""
    mantissa, _, exponent = f"{value:.2e}".partition("e")
    return f"{mantissa}e{int(exponent)}"
