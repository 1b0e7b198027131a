"""Writes talk.ipynb from talk.py: each `# %%` cell of the script becomes a notebook cell
(`# %% [markdown]` cells become Markdown, their `# ` prefixes removed), so the notebook and
the script CI runs are the same code. Run it after editing talk.py:

    python examples/python/notebook.py
"""

import json
import pathlib

HERE = pathlib.Path(__file__).resolve().parent


def cells(script):
    """The cells of a percent-format script: (kind, source lines)."""
    out = []
    for block in script.split("# %%")[1:]:
        header, _, body = block.partition("\n")
        kind = "markdown" if "[markdown]" in header else "code"
        lines = body.strip("\n").splitlines()
        if kind == "markdown":
            lines = [line[2:] if line.startswith("# ") else line.lstrip("#") for line in lines]
        out.append((kind, lines))
    return out


def notebook(script):
    """The notebook (nbformat 4) of `script`, without outputs."""
    made = []
    for kind, lines in cells(script):
        source = [line + "\n" for line in lines[:-1]] + lines[-1:]
        cell = {"cell_type": kind, "metadata": {}, "source": source}
        if kind == "code":
            cell.update(execution_count=None, outputs=[])
        made.append(cell)
    return {
        "cells": made,
        "metadata": {
            "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
            "language_info": {"name": "python"},
        },
        "nbformat": 4,
        "nbformat_minor": 5,
    }


def text(script):
    return json.dumps(notebook(script), indent=1, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    script = (HERE / "talk.py").read_text()
    (HERE / "talk.ipynb").write_text(text(script))
    print(HERE / "talk.ipynb")
