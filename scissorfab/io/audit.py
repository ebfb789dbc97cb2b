"""The auditor that design and structure files are read with (the ezdxf auditor pattern).

A reader checks every key, reports each broken rule to an :class:`Audit` as a
:class:`~scissorfab.errors.Problem` (``file: key: rule``, with its :class:`Code`), and
raises once with all of them: the message is the first line, and how many more there are.
"""

from __future__ import annotations

from ..errors import Code, DesignError, Problem, ScissorfabError, summary

__all__ = ["Audit"]


class Audit:
    """Collects the problems of one input.

    Parameters
    ----------
    label : str
        The file (or other input) the problems are in: every problem's ``where``.
    error : type
        The :class:`ScissorfabError` subclass :meth:`raise_if_any` raises.
    one_line : bool
        Fold every rule onto one line (a rule may quote a parser's message).
    """

    def __init__(self, label: str, *, error: type[ScissorfabError] = DesignError,
                 one_line: bool = True):
        self.label = label
        self.error = error
        self.one_line = one_line
        self.problems: list = []

    def add(self, key: str, rule: str, code: Code = Code.VALUE) -> None:
        if self.one_line:
            rule = " ".join(str(rule).split())
        self.problems.append(Problem(key, rule, code, where=self.label))

    def raise_if_any(self) -> None:
        if self.problems:
            raise self.error(summary(self.problems, noun="problem"), self.problems)
