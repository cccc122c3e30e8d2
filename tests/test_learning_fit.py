"""The shared training loop (`skills.learning.fit`) on a one-parameter model: which checkpoint it
keeps, resetting to the best, what it records."""

import numpy as np
import pytest
import torch

from skills.learning.fit import FitConfig, FitTask, fit


def _toy_fit(config, keep="best", on_epoch=None):
    """`fit` on a one-parameter model whose training examples pull it to 5 and validation to 0.5:
    (result, model, [(epoch, w) per save])."""
    saved = []

    def save(model, history):
        saved.append((history[-1]["epoch"], model.w.item()))
        return "ckpt"

    model = torch.nn.Module()
    model.w = torch.nn.Parameter(torch.zeros(1))
    task = FitTask("toy", model, lambda demo, rng, train: 5.0 if train else 0.5,
                   lambda model, target: ((model.w - target).square().sum(), {}), save, keep=keep)
    return fit(task, [object()], [object()], config, seed=0, progress=False, on_epoch=on_epoch), model, saved


@pytest.mark.parametrize("reset", [False, True])
def test_fit_keeps_the_best_validation_checkpoint_and_can_reset_to_it(reset):
    """Validation improves, then worsens as w overshoots 0.5 on its way to 5: the best epoch is
    saved, and with reset_to_best the weights return to it after every worse epoch."""
    result, model, saved = _toy_fit(FitConfig(epochs=6, batch_size=1, lr=0.3, weight_decay=0.0, grad_clip=0.0,
                                              reset_to_best=reset))
    val = [h["val"]["loss"] for h in result.history]
    assert result.best_loss == min(val) and result.best_epoch == int(np.argmin(val)) == saved[-1][0]
    assert result.best_epoch < 5 and val[-1] > result.best_loss  # later epochs overshoot
    if reset:  # the last epoch was worse, so the weights are back at the best checkpoint's
        assert model.w.item() == saved[-1][1]
    else:
        assert model.w.item() > saved[-1][1] + 0.2


def test_fit_keeping_the_last_checkpoint_saves_every_epoch_and_reports_it():
    epochs = []
    result, _, saved = _toy_fit(FitConfig(epochs=4, batch_size=1, lr=0.3, weight_decay=0.0, grad_clip=0.0),
                                keep="last", on_epoch=lambda r: epochs.append(len(r.history)))
    assert [e for e, _ in saved] == [0, 1, 2, 3] and epochs == [1, 2, 3, 4]
    assert result.best_epoch == 3 and result.best_metrics == result.history[-1]["val"]
    assert result.samples == 4 and result.seconds_per_sample > 0 and result.seconds >= result.train_seconds


def test_fit_refuses_a_keep_rule_it_does_not_know_or_a_reset_with_the_last():
    with pytest.raises(ValueError, match="cannot reset to the best"):
        _toy_fit(FitConfig(epochs=1, reset_to_best=True), keep="last")
    with pytest.raises(ValueError, match="unknown keep rule"):
        _toy_fit(FitConfig(epochs=1), keep="first")
