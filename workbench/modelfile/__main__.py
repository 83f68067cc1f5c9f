"""``python -m workbench.modelfile --reference``: the model file's reference (Markdown)."""

import sys

from .writing import reference_markdown

if sys.argv[1:] != ["--reference"]:
    sys.exit("usage: python -m workbench.modelfile --reference > docs/model-file.md")
sys.stdout.write(reference_markdown())
