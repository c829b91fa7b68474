"""The paper's Figs. 1-3 and the summary table (same as `quadshield paper --out out/paper`)."""

from pathlib import Path

from quadshield import paper

if __name__ == "__main__":
    paper.run(Path("out/paper"))
