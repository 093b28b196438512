"""The README's Python blocks run as written (the API tour a new user copies first)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 3
    monkeypatch.chdir(tmp_path)  # the tour writes out/templates/pr2.npz
    namespace: dict = {}
    exec(compile("\n".join(blocks), str(README), "exec"), namespace)  # noqa: S102
    assert int(namespace["result"].status) in (0, 1)
    assert namespace["outcomes"].success_paper.shape == (16,)
    assert (tmp_path / "out" / "templates" / "pr2.npz").is_file()
