#!/usr/bin/env python3
"""Check that every relative markdown link ](path) in README.md, CHANGELOG.md and docs/**/*.md
resolves to an existing file. Run from the repository root: python3 docs/check_links.py"""
import re, os, sys, glob
root = sys.argv[1] if len(sys.argv) > 1 else '.'
files = [os.path.join(root, 'README.md'), os.path.join(root, 'CHANGELOG.md')] + glob.glob(os.path.join(root, 'docs/**/*.md'), recursive=True)
bad = 0; n = 0
for f in files:
    if not os.path.exists(f): continue
    text = open(f, encoding='utf-8').read()
    text = re.sub(r'```.*?```', '', text, flags=re.S)
    for m in re.finditer(r'\]\(([^)\s]+)\)', text):
        target = m.group(1)
        if re.match(r'^[a-z]+://', target) or target.startswith('mailto:') or target.startswith('#'):
            continue
        path = target.split('#')[0]
        n += 1
        full = os.path.normpath(os.path.join(os.path.dirname(f), path))
        if not os.path.exists(full):
            print(f'{f}: broken link {target}'); bad += 1
print(f'{n} relative links checked, {bad} broken')
sys.exit(1 if bad else 0)
