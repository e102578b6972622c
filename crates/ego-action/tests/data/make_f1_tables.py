#!/usr/bin/env python3
"""Writes the references the F1 tests check against, from Python's own Unicode data:

- `isalnum.txt`: the Unicode version, then the code point ranges of each general
  category (`category first last`, hex). `str.isalnum` is true exactly for L* and N*
  (checked below over every code point), which is what DESIGN.md's "letter or digit"
  means.
- `f1_cases.json`: texts and their tokens and F1 by the definition written in Python.

Run from this folder: python3 make_f1_tables.py
"""
import json
import sys
import unicodedata


def main():
    ranges = []
    for c in range(sys.maxunicode + 1):
        ch = chr(c)
        cat = unicodedata.category(ch)
        assert ch.isalnum() == cat.startswith(("L", "N")), hex(c)
        if ranges and ranges[-1][0] == cat and ranges[-1][2] == c - 1:
            ranges[-1][2] = c
        else:
            ranges.append([cat, c, c])
    with open("isalnum.txt", "w") as f:
        f.write(f"unicode {unicodedata.unidata_version}\n")
        for cat, a, b in ranges:
            f.write(f"{cat} {a:x} {b:x}\n")

    def tokens(text):
        return "".join(c if c.isalnum() else " " for c in text.lower()).split()

    def f1(p, r):
        p, r = tokens(p), tokens(r)
        if not p and not r:
            return 1.0
        if not p or not r:
            return 0.0
        counts = {}
        for t in r:
            counts[t] = counts.get(t, 0) + 1
        overlap = 0
        for t in p:
            if counts.get(t, 0) > 0:
                counts[t] -= 1
                overlap += 1
        if overlap == 0:
            return 0.0
        prec, rec = overlap / len(p), overlap / len(r)
        return 2 * prec * rec / (prec + rec)

    pairs = [
        ("ΟΔΟΣ", "οδος"),
        ("ΟΔΟΣ ΚΑΛΟΣ", "οδος καλος"),
        ("हिन्दी", "ह न द"),
        ("Ⓐ circled", "circled"),
        ("Straße", "STRASSE"),
        ("İstanbul", "istanbul"),
        ("ǅemal", "džemal"),
        ("½ cup", "cup"),
        ("Ask \"Where's the BATH-room?\"", "ask where s the bath room"),
        ("拿起杯子", "拿起杯子"),
        ("Pick up the ｃｕｐ", "pick up the cup"),
        ("café", "cafe\u0301"),
        ("x²", "x2"),
        ("Ⅻ o'clock", "xii oclock"),
        ("", ""),
    ]
    cases = [
        {"predicted": p, "reference": r, "tokens_predicted": tokens(p), "tokens_reference": tokens(r), "f1": f1(p, r)}
        for p, r in pairs
    ]
    with open("f1_cases.json", "w") as f:
        json.dump({"unicode": unicodedata.unidata_version, "cases": cases}, f, ensure_ascii=False, indent=1)
        f.write("\n")


main()
