"""The scene-format reference in Markdown, generated from the schema.

``scenes/README.md`` holds this text between two marker lines; a test checks
it is identical to what :func:`format_reference` makes now, and
``python -m breakdem.scene.reference scenes/README.md`` rewrites it.
"""

from __future__ import annotations

import pathlib
import sys

from breakdem.scene import schema

BEGIN = "<!-- BEGIN GENERATED FORMAT REFERENCE (python -m breakdem.scene.reference scenes/README.md) -->"
END = "<!-- END GENERATED FORMAT REFERENCE -->"


def _default(key: schema.Key) -> str:
    if key.required:
        return "**required**"
    if key.default is None or key.default == {} or key.default == []:
        return "not set"
    value = key.default
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"`{value}`"


def _key_rows(keys) -> list[str]:
    rows = ["| key | expects | default | meaning |", "|---|---|---|---|"]
    for key in keys:
        doc = key.doc.replace("|", "\\|")
        rows.append(f"| `{key.name}` | {key.expected()} | {_default(key)} | {doc} |")
    return rows


def _rules(spec: schema.TableSpec, kind: str | None) -> list[str]:
    lines = []
    for group in spec.rules_for(kind, "exactly_one_of"):
        lines.append(f"- exactly one of {', '.join(f'`{n}`' for n in group)}")
    for group in spec.rules_for(kind, "at_least_one_of"):
        lines.append(f"- at least one of {', '.join(f'`{n}`' for n in group)} (booleans: true)")
    for group in spec.rules_for(kind, "at_most_one_of"):
        lines.append(f"- at most one of {', '.join(f'`{n}`' for n in group)}")
    for a, b in spec.rules_for(kind, "less_than"):
        lines.append(f"- `{a}` < `{b}` (componentwise)")
    for check in spec.rules_for(kind, "checks"):
        name, *args = check.split(":")
        lines.append({"descending": f"- `{args[0]}` strictly decreasing (coarsest first)",
                      "fractions_of": f"- `{args[0]}`: one per class between the `{args[-1]}`, "
                                      "summing to 1"}[name])
    return (["", "Rules:"] + lines) if lines else []


def format_reference() -> str:
    """The Markdown reference of every table and key of the scene format."""
    out: list[str] = []
    for spec in schema.TABLES:
        header = f"[[{spec.name}]]" if spec.array else f"[{spec.name}]"
        out += [f"### `{header}`" + (" (required)" if spec.required else ""), "", spec.doc, ""]
        if spec.kinds:
            out += _key_rows(spec.keys) + _rules(spec, None)
            for kind, (doc, keys) in spec.kinds.items():
                out += ["", f"#### `kind = \"{kind}\"`", "", doc, ""] + _key_rows(keys) + _rules(spec, kind)
        else:
            out += _key_rows(spec.keys) + _rules(spec, None)
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def splice(readme_text: str) -> str:
    """``readme_text`` with the generated part replaced by the current reference."""
    head, rest = readme_text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + "\n\n" + format_reference() + "\n" + END + tail


if __name__ == "__main__":  # pragma: no cover
    path = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "scenes/README.md")
    path.write_text(splice(path.read_text(encoding="utf-8")), encoding="utf-8")
    print(f"rewrote the format reference in {path}")
