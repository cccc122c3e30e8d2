"""Skills act on observations only: no skill module reaches the simulator or its ground truth."""

from pathlib import Path

SKILLS = Path(__file__).resolve().parents[1] / "skills"
FORBIDDEN = ("ground_truth", "import mujoco", ".data.", "qpos", "instance_labels")


def test_no_skill_module_reads_the_simulator():
    offenders = []
    for path in SKILLS.rglob("*.py"):
        text = path.read_text()
        offenders += [f"{path.relative_to(SKILLS)}: {word}" for word in FORBIDDEN if word in text]
    assert offenders == []
