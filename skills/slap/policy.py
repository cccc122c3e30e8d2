"""Run-time SLAP: pi_I then pi_R on one observation's cloud, with timings.

`SlapPolicy.predict` takes the base-frame cloud (with the detector's mask channel), the
instruction, the proprioception and either a keyframe count or a skill name (whose count was
recorded at training), and returns a `SlapPrediction`: the interaction point, every voxel of P
with its score (the top 5 % make the paper's attention picture), and the keyframes in the base
frame (p_I + dp, unit quaternions, gripper; pi_R reads face-aligned crops for the skills its
checkpoint was trained so on, `skills.slap.alignment`). Skills execute the keyframes; this module only
predicts. `MonolithicBaselinePolicy` gives the ablation's keyframes with the same call.

Preprocessing uses a generator seeded per call (``seed``), so the same input gives the same
prediction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from perception.pointcloud import BASE_FRAME, PointCloud
from skills.slap.alignment import FaceAlignment, turn_points, turn_quaternions
from skills.slap.approach import ApproachTable
from skills.slap.checkpoint import load_checkpoint
from skills.slap.inputs import crop_input, scene_input
from skills.slap.language import InstructionEmbedder, MiniLMEmbedder

ATTENTION_SHARE = 0.05


@dataclass(frozen=True, eq=False)
class SlapPrediction:
    """Fields:
        interaction_point: (3,) p_I, base frame (m); None for the monolithic baseline.
        voxels: (M, 3) the set P; scores: (M,) pi_I's logits per voxel (empty for the baseline).
        positions: (K, 3) keyframe positions, base frame; quaternions: (K, 4) unit (w, x, y, z);
        gripper: (K,) probability the gripper is closed; gripper_closed: (K,) bool at 0.5.
        timings_ms: "embed", "interaction", "relative_action" (or "monolithic"), "total".
        frame_yaw: the face direction pi_R's crop was aligned with (rad, base frame; see
            `skills.slap.alignment`), None where it read the base frame; frame_fitted: whether
            that direction came from a face fit at p_I (else the skill's demo median).
    """

    interaction_point: np.ndarray | None
    voxels: np.ndarray
    scores: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: np.ndarray
    timings_ms: dict[str, float] = field(default_factory=dict)
    frame_yaw: float | None = None
    frame_fitted: bool = False

    @property
    def gripper_closed(self) -> np.ndarray:
        return self.gripper >= 0.5

    def attention(self, share: float = ATTENTION_SHARE) -> np.ndarray:
        """Indices of the top ``share`` of voxels by score (at least one), best first."""
        if not len(self.scores):
            return np.zeros(0, dtype=np.int64)
        k = max(1, int(np.ceil(share * len(self.scores))))
        return np.argsort(-self.scores, kind="stable")[:k]


def _check_cloud(cloud: PointCloud) -> None:
    if cloud.frame != BASE_FRAME:
        raise ValueError(f"SLAP predicts on a {BASE_FRAME!r}-frame cloud, got {cloud.frame!r}")
    if not len(cloud):
        raise ValueError("SLAP needs a non-empty point cloud")


class _Base:
    """What both policies share: the text embedder (checked against the checkpoints'), thread
    count and the skill -> keyframe count table."""

    def __init__(self, embedder: InstructionEmbedder | None, threads: int | None, expected: str,
                 skills: dict[str, int]) -> None:
        self.skills = skills
        if threads is not None:
            torch.set_num_threads(threads)
        self.embedder = embedder if embedder is not None else MiniLMEmbedder()
        if self.embedder.name != expected:
            raise ValueError(f"the checkpoints were trained with the {expected!r} text embedder, "
                             f"got {self.embedder.name!r}")

    def _keyframes(self, skill: str | None, num_keyframes: int | None) -> int:
        if num_keyframes is not None:
            return int(num_keyframes)
        if skill is None:
            raise ValueError("give num_keyframes or a skill name")
        if skill not in self.skills:
            raise ValueError(f"unknown skill {skill!r}; trained skills: {', '.join(sorted(self.skills)) or 'none'}")
        return int(self.skills[skill])

    def _embed(self, instruction: str) -> tuple[torch.Tensor, float]:
        t = time.perf_counter()
        language = torch.as_tensor(self.embedder.embed(instruction))
        return language, (time.perf_counter() - t) * 1e3


def average_quaternions(quaternions: np.ndarray) -> np.ndarray:
    """(N, K, 4) unit quaternions of N members -> (K, 4): each member's sign matched to the
    first's (q and -q are one rotation), averaged and normalised; close rotations, as an
    ensemble's are, average this way to within a fraction of their spread."""
    q = np.asarray(quaternions, dtype=np.float64)
    signs = np.where(np.sum(q * q[:1], axis=-1, keepdims=True) < 0.0, -1.0, 1.0)
    mean = (q * signs).mean(axis=0)
    return (mean / np.linalg.norm(mean, axis=-1, keepdims=True)).astype(np.float32)


class SlapPolicy:
    """pi_I + pi_R from a `train_slap` output folder (``folder/interaction``, ``folder/relative_action``).

    Further pi_I checkpoints in ``folder/interaction_*`` (other seeds, say) make an ensemble:
    their log-softmax voxel scores are averaged over the one voxel set P, so they must share
    their input settings. One pi_I's argmax moves with its training seed (seen on dev
    seeds); the average is steadier, at one pi_I pass more per member. Further pi_R
    checkpoints in ``folder/relative_action_*`` do the same for the keyframes: each member
    predicts at the one interaction point in its own frame (its face alignment), and positions,
    gripper probabilities and sign-matched quaternions are averaged in the base frame; they must
    know the same skills with the same keyframe counts. The approach table and the reported
    alignment are the first member's (``folder/relative_action``).

    ``embedder`` defaults to MiniLM (a few seconds to load on first use; pass the detector's
    `TextEncoder` wrapped in `MiniLMEmbedder` to share it). ``threads`` sets torch's thread count.
    """

    def __init__(self, folder: str | Path, embedder: InstructionEmbedder | None = None,
                 threads: int | None = None) -> None:
        folder = Path(folder)
        self.interaction = load_checkpoint(folder / "interaction", expect="interaction")
        self.interaction_members = [self.interaction] + [
            load_checkpoint(extra, expect="interaction") for extra in sorted(folder.glob("interaction_*"))]
        for member in self.interaction_members[1:]:
            if member.inputs != self.interaction.inputs:
                raise ValueError(f"the pi_I checkpoints in {folder} were trained on different scene inputs; "
                                 "an ensemble needs one voxel set")
        self.relative = load_checkpoint(folder / "relative_action", expect="relative_action")
        self.skills: dict[str, int] = dict(self.relative.meta.get("skills", {}))
        self.relative_members = [self.relative] + [
            load_checkpoint(extra, expect="relative_action") for extra in sorted(folder.glob("relative_action_*"))]
        for member in self.relative_members[1:]:
            if dict(member.meta.get("skills", {})) != self.skills:
                raise ValueError(f"the pi_R checkpoints in {folder} know different skills or keyframe counts; "
                                 "an ensemble needs the same ones")
        self.member_alignments = [FaceAlignment.from_meta(m.meta.get("face_alignment"))
                                  for m in self.relative_members]
        self.instructions: dict[str, list[str]] = dict(self.relative.meta.get("instructions", {}))
        # The demos' start poses in their face frames (None for checkpoints from before the approach step).
        self.approach: ApproachTable | None = ApproachTable.from_meta(self.relative.meta.get("approach"))
        # Which skills pi_R reads face-aligned (None for checkpoints trained in the base frame).
        self.alignment: FaceAlignment | None = self.member_alignments[0]
        names = {c.meta.get("embedder", MiniLMEmbedder.name) for c in (*self.interaction_members,
                                                                       *self.relative_members)}
        if len(names) != 1:
            raise ValueError(f"pi_I and pi_R in {folder} were trained with different text embedders: {sorted(names)}")
        self._base = _Base(embedder, threads, names.pop(), self.skills)

    @property
    def embedder(self) -> InstructionEmbedder:
        return self._base.embedder

    @torch.no_grad()
    def predict_interaction(self, cloud: PointCloud, language: torch.Tensor | np.ndarray, proprio: np.ndarray,
                            seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """pi_I alone: (p_I (3,), P (M, 3), scores (M,)); ``language`` = ``self.embedder.embed(text)``."""
        language = torch.as_tensor(language)
        scene = scene_input(cloud, self.interaction.inputs, np.random.default_rng(seed))
        proprio_t = torch.as_tensor(proprio, dtype=torch.float32)
        members = [m.model(scene.xyz, scene.features, scene.centres, language, proprio_t)
                   for m in self.interaction_members]
        scores = members[0] if len(members) == 1 else torch.stack(
            [torch.log_softmax(m, dim=-1) for m in members]).mean(dim=0)
        best = int(torch.argmax(scores))
        return scene.centres[best].numpy().copy(), scene.centres.numpy(), scores.numpy()

    @torch.no_grad()
    def predict_keyframes(self, cloud: PointCloud, interaction_point: np.ndarray,
                          language: torch.Tensor | np.ndarray, proprio: np.ndarray, num_keyframes: int,
                          seed: int = 0, skill: str | None = None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None, bool]:
        """pi_R alone at a given interaction point: (positions (K, 3) base frame, quaternions,
        gripper prob, the face direction the first member's crop was aligned with or None,
        whether it was fitted); the members' average for an ensemble (class docstring).
        ``skill`` picks the face alignment of a skill trained with one."""
        language = torch.as_tensor(language)
        point = np.asarray(interaction_point, np.float32).reshape(3)
        predictions = [self._member_keyframes(member, alignment, cloud, point, language, proprio, num_keyframes,
                                              seed, skill)
                       for member, alignment in zip(self.relative_members, self.member_alignments, strict=True)]
        positions, quaternions, gripper, yaw, fitted = predictions[0]
        if len(predictions) > 1:
            positions = np.mean([p[0] for p in predictions], axis=0)
            quaternions = average_quaternions(np.stack([p[1] for p in predictions]))
            gripper = np.mean([p[2] for p in predictions], axis=0)
        return positions, quaternions, gripper, yaw, fitted

    def _member_keyframes(self, member, alignment: FaceAlignment | None, cloud: PointCloud, point: np.ndarray,
                          language: torch.Tensor, proprio: np.ndarray, num_keyframes: int, seed: int,
                          skill: str | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None, bool]:
        """One pi_R checkpoint's keyframes in the base frame (see `predict_keyframes`)."""
        yaw, fitted = None, False
        if alignment is not None and alignment.aligned(skill):
            yaw, fitted = alignment.yaw(skill, cloud, point)
            near = cloud.select(cloud.within(point, 2.0 * member.inputs.crop_radius))
            cloud = PointCloud(turn_points(near.xyz, point, -yaw), near.rgb, near.frame, near.channels)
        crop = crop_input(cloud, point, member.inputs, np.random.default_rng(seed))
        dp, q, g = member.model(crop, language.reshape(-1, language.shape[-1])[0],
                                torch.as_tensor(proprio, dtype=torch.float32), num_keyframes)
        positions, quaternions = point + dp.numpy(), q.numpy()
        if yaw is not None:
            positions, quaternions = turn_points(positions, point, yaw), turn_quaternions(quaternions, yaw)
        return positions, quaternions, torch.sigmoid(g).numpy(), yaw, fitted

    def predict(self, cloud: PointCloud, instruction: str, proprio: np.ndarray, num_keyframes: int | None = None,
                skill: str | None = None, seed: int = 0) -> SlapPrediction:
        """The interaction point and the skill's keyframes for one observation.

        ``cloud``: base frame with the mask channel the models were trained with; ``proprio``: (8,)
        in `PROPRIO_FIELDS` order; ``num_keyframes`` or ``skill`` (its trained keyframe count;
        only a call naming a face-aligned skill gets its aligned pi_R).
        """
        _check_cloud(cloud)
        k = self._base._keyframes(skill, num_keyframes)
        start = time.perf_counter()
        language, embed_ms = self._base._embed(instruction)
        t = time.perf_counter()
        point, voxels, scores = self.predict_interaction(cloud, language, proprio, seed)
        interaction_ms = (time.perf_counter() - t) * 1e3
        t = time.perf_counter()
        positions, quaternions, gripper, yaw, fitted = self.predict_keyframes(cloud, point, language, proprio, k,
                                                                              seed, skill)
        relative_ms = (time.perf_counter() - t) * 1e3
        return SlapPrediction(point, voxels, scores, positions, quaternions, gripper,
                              {"embed": embed_ms, "interaction": interaction_ms, "relative_action": relative_ms,
                               "total": (time.perf_counter() - start) * 1e3}, yaw, fitted)


class MonolithicBaselinePolicy:
    """The ablation baseline from ``folder/monolithic``: keyframes straight from the scene."""

    def __init__(self, folder: str | Path, embedder: InstructionEmbedder | None = None,
                 threads: int | None = None) -> None:
        self.checkpoint = load_checkpoint(Path(folder) / "monolithic", expect="monolithic")
        self.skills: dict[str, int] = dict(self.checkpoint.meta.get("skills", {}))
        self._base = _Base(embedder, threads, self.checkpoint.meta.get("embedder", MiniLMEmbedder.name),
                           self.skills)

    @torch.no_grad()
    def predict(self, cloud: PointCloud, instruction: str, proprio: np.ndarray, num_keyframes: int | None = None,
                skill: str | None = None, seed: int = 0) -> SlapPrediction:
        _check_cloud(cloud)
        k = self._base._keyframes(skill, num_keyframes)
        start = time.perf_counter()
        language, embed_ms = self._base._embed(instruction)
        t = time.perf_counter()
        scene = scene_input(cloud, self.checkpoint.inputs, np.random.default_rng(seed))
        pos, q, g = self.checkpoint.model(scene.xyz, scene.features, scene.centres, language,
                                          torch.as_tensor(proprio, dtype=torch.float32), k)
        ms = (time.perf_counter() - t) * 1e3
        return SlapPrediction(None, scene.centres.numpy(), np.zeros(0, np.float32), pos.numpy(), q.numpy(),
                              torch.sigmoid(g).numpy(), {"embed": embed_ms, "monolithic": ms,
                                                         "total": (time.perf_counter() - start) * 1e3})
