"""Which code made a run: the commit, the status and the diff of the tree, written into the run folder.

rsl_rl's logger does the same for its runs (``git/<repo>.diff``, GitPython); this is that record for
the vmts trainer, so a run needs no frozen copy of the code beside it. A run resumed later gets a
second record named after the iteration it resumed from.
"""

from __future__ import annotations

from pathlib import Path

import vmts
from vmts.outputs import atomic_write_text


def record_code_state(run_dir: Path, resumed_at: int | None = None) -> Path:
    """Write ``git/vmts.diff`` (``git/vmts_resume_<it>.diff`` for a resumed run); its path.

    Outside a git checkout (an installed package) the record holds the package version and says so.
    """
    import git  # GitPython, a dependency of rsl_rl

    name = "vmts.diff" if resumed_at is None else f"vmts_resume_{resumed_at}.diff"
    path = run_dir / "git" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        repo = git.Repo(Path(vmts.__file__).resolve().parent, search_parent_directories=True)
        head = repo.head.commit
        text = (
            f"--- git commit ---\n{head.hexsha}\n\n\n"
            f"--- git status ---\n{repo.git.status()}\n\n\n"
            f"--- git diff ---\n{repo.git.diff(head.tree)}\n"
        )
    except Exception as exc:  # no checkout, no git binary, a detached worktree...
        version = getattr(vmts, "__version__", "unknown")
        text = f"--- no git checkout ---\nvmts {version} ({type(exc).__name__}: {exc})\n"
    return atomic_write_text(path, text)
