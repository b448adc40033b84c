#!/usr/bin/env python3
"""Writes es-words.txt: the most frequent Spanish words, with their
frequencies, from the PyPI package wordfreq (3.1.1). PocketSphinx's Spanish
background model is made of them (server/src/speech/pocketsphinx/spanish.rs).

Run: python3 -m venv /tmp/wf && /tmp/wf/bin/pip install wordfreq==3.1.1 &&
     /tmp/wf/bin/python server/lexicon/make-es-words.py > server/lexicon/es-words.txt
"""
import re
import wordfreq

N_WORDS = 5000
SPANISH_WORD = re.compile(r"^[a-záéíóúüñ]+$")

print("# The 5000 most frequent Spanish words and their frequency per billion words,")
print("# from wordfreq 3.1.1 (PyPI; data CC BY-SA 4.0, Robyn Speer and contributors),")
print("# made by server/lexicon/make-es-words.py. Single letters other than the words")
print("# a, e, o, u and y are left out.")
n_written = 0
for word in wordfreq.top_n_list("es", 4 * N_WORDS):
    if not SPANISH_WORD.match(word):
        continue
    if len(word) == 1 and word not in "aeouy":
        continue
    frequency_per_billion = round(wordfreq.word_frequency(word, "es") * 1e9)
    print(f"{word} {frequency_per_billion}")
    n_written += 1
    if n_written == N_WORDS:
        break
