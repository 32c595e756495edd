"""Training recipes of the learned perception network (plain data: no torch here).

A recipe fixes everything that decides the weights: the houses (training and validation seeds,
split by house, never by view), views per house, input size, network width, optimisation and loss
weights, and the number of torch threads. ``fasteqa perception train --recipe NAME`` runs one;
``--houses``/``--seed`` override the training houses (the validation houses follow them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from fasteqa.errors import ConfigError


@dataclass(frozen=True)
class Recipe:
    name: str = "default"
    train_seed: int = 20000
    """First training house seed; houses train_seed, train_seed + 1, ..."""
    train_houses: int = 160
    val_seed: int = 21000
    """First validation house seed (never a training house)."""
    val_houses: int = 20
    views_per_house: int = 40
    view_seed: int = 0
    input_size: tuple[int, int] = (160, 120)
    """(w, h) of the network input; the agent's 640x480 frame is box-averaged to it."""
    width: int = 24
    """Channels of the first stage (then 1.5x, 2x, 3x)."""
    use_depth: bool = True
    epochs: int = 12
    batch_size: int = 32
    lr: float = 3e-3
    weight_decay: float = 1e-4
    warmup_fraction: float = 0.05
    loss_weights: tuple[tuple[str, float], ...] = (
        ("category", 1.0), ("room", 0.5), ("color", 0.5), ("state", 0.25), ("surface", 0.25),
        ("dominant_room", 0.5), ("presence", 0.5),
    )  # fmt: skip
    class_weight_power: float = 0.5
    """Category loss weights (frequency / median frequency) ** -power, clipped to [0.2, 5]."""
    presence_label_fraction: float = 0.005
    """A category is a presence label of a view when it covers at least this share of it."""
    flip: bool = True
    """Random horizontal flips (labels flip with the image)."""
    seed: int = 0
    threads: int = 2
    render_workers: int = 2
    house_generator: int = 1
    """Version of the house generator of the training and validation houses
    (``HouseConfig.generator_version``): 1, the houses the shipped model was trained on."""

    def with_houses(self, houses: int | None, seed: int | None) -> Recipe:
        """The recipe with other training houses; validation houses stay disjoint from them."""
        train_houses = self.train_houses if houses is None else int(houses)
        train_seed = self.train_seed if seed is None else int(seed)
        if train_houses < 1:
            raise ConfigError(f"--houses must be at least 1, got {train_houses}")
        val_seed = self.val_seed
        if train_seed <= val_seed < train_seed + train_houses or (
            val_seed <= train_seed < val_seed + self.val_houses
        ):
            val_seed = train_seed + train_houses + 1000
        return dataclasses.replace(self, train_houses=train_houses, train_seed=train_seed, val_seed=val_seed)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["input_size"] = list(self.input_size)
        d["loss_weights"] = dict(self.loss_weights)
        if d["house_generator"] == 1:  # the model cards written before the field existed
            del d["house_generator"]
        return d


RECIPES: dict[str, Recipe] = {
    "default": Recipe(),
    # A run of under a minute for tests and a first look: 4 houses, 2 epochs, a narrow network.
    "tiny": Recipe(
        name="tiny",
        train_houses=4,
        val_houses=2,
        views_per_house=8,
        width=8,
        epochs=2,
        batch_size=8,
        render_workers=1,
        threads=1,
    ),  # fmt: skip
}


def get_recipe(name: str) -> Recipe:
    if name not in RECIPES:
        raise ConfigError(f"unknown perception recipe {name!r}; valid: {', '.join(RECIPES)}")
    return RECIPES[name]
