"""The configuration of one ``relief-train`` run: frozen dataclasses, saved into every checkpoint."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from relief.settings import check, setting
from train.losses import LossParams
from train.schedule import SCHEDULES


@dataclass(frozen=True)
class Stage:
    """One training stage.

    Attributes:
        name: the stage's (and its exported model's) name, e.g. ``snet-l2``.
        network: a variant of :data:`relief.networks.VARIANTS`.
        loss: ``l2``, ``l1``, ``normal`` or ``detail``.
        epochs: the most epochs; early stopping may end the stage sooner.
        init_from: a previous stage whose best weights start this one (fine-tuning).
        style: the ``relief-predict --style`` this stage's model serves (None for DNet).
    """

    name: str
    network: str
    loss: str
    epochs: int
    init_from: str | None = None
    style: str | None = None


# The paper's schedule: SNet on L2s for 30 epochs (Adam, 2e-4), then fine-tuned 5 epochs on
# L1s and 5 on Ln for the three styles; DNet on Ld.
PAPER_STAGES = (
    Stage("snet-l2", "snet", "l2", 30, style="l2"),
    Stage("snet-l1", "snet", "l1", 5, init_from="snet-l2", style="l1"),
    Stage("snet-normal", "snet", "normal", 5, init_from="snet-l2", style="normal"),
    Stage("dnet", "dnet", "detail", 30),
)


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a run.

    Attributes:
        data: the shard folder.
        stages: the schedule, run in order.
        lr: Adam's learning rate.
        lr_schedule: how the rate moves through a stage (:func:`train.schedule.learning_rate`):
            ``constant`` or ``cosine``; None (a run from before the setting) is constant.
        batch_size: per process.
        crop: square training crop, pixels (the whole image if it is smaller).
        workers: data-loader worker processes per process.
        seed: every random choice of the run (data order, crops, jitter, initial weights).
        val_every: every ``val_every``-th shard (scene) is held out for validation; photos
            under lights of the manifest's validation split are held out too.
        val_data: a separate shard folder to validate on instead (then all of ``data`` trains).
        init_model: a model file (a relief-train export) whose weights start the first SNet
            stage that starts from no earlier stage; a dome network's weights widen to a
            canvas variant (:func:`relief.networks.widen_to_canvas`), which then gives the
            dome network's output until it learns from the canvases.
        init_model_sha256: the SHA-256 of ``init_model``'s weights when the run started
            (recorded by :func:`train.trainer.train`, not given): a resumed run whose file
            has changed since is refused, and the exported model names the weights it
            really started from.
        patience: validations without improvement before a stage stops early.
        checkpoint_every: steps between checkpoints (and at the end of every epoch).
        log_every: steps between TensorBoard scalars; images every 10 logs.
        augmentation: the photometric augmentation of :mod:`train.augment` (``colour`` or ``camera``).
        shuffle_buffer: samples mixed in each worker's shuffle buffer.
        loss: the loss constants.
    """

    data: str
    stages: tuple[Stage, ...] = PAPER_STAGES
    lr: float = setting(2e-4, kind="float", low=0, low_open=True, high=1.0, help="Adam's learning rate.")
    lr_schedule: str | None = setting(None, kind="choice", choices=SCHEDULES, optional=True, default_text="constant",
                                      help="The learning rate through each stage: constant, or cosine (from --lr "
                                           "down to 0 at the stage's last epoch).")
    batch_size: int = setting(8, kind="int", low=1, high=4096, help="Crops per step and process.")
    crop: int = setting(256, kind="int", unit="px", low=16, high=8192, help="Square training crop.")
    workers: int = setting(2, kind="int", low=0, high=256, help="Data-loader worker processes.")
    seed: int = setting(
        0, kind="int", low=0, high=2**32 - 1, help="Every random choice of the run (order, crops, jitter, weights)."
    )
    val_every: int = setting(10, kind="int", low=0, high=1_000_000, help="Hold out every N-th scene (0: none).")
    val_data: str | None = setting(None, kind="path", folder=True, optional=True,
                                   help="Validate on this shard folder instead (then every scene of DATA trains; "
                                        "--val-every is unused).")
    init_model: str | None = setting(None, kind="path", optional=True,
                                     help="Start the first SNet stage from this model file's weights (a dome network "
                                          "widens to a canvas variant), instead of at random.")
    init_model_sha256: str | None = None
    patience: int = setting(
        3, kind="int", low=1, high=1000, help="Epochs without validation gain before a stage stops."
    )
    checkpoint_every: int = setting(200, kind="int", low=1, high=10**9, help="Steps between checkpoints.")
    log_every: int = setting(
        20, kind="int", low=1, high=10**9, help="Steps between logged losses (images every 10 logs)."
    )
    augmentation: str = setting("camera", kind="choice", choices=("colour", "camera"),
                                help="Photometric augmentation of the training photos: colour (exposure, white "
                                     "balance, saturation, contrast) or camera (also tone curve, vignetting, "
                                     "chromatic aberration, sensor noise, sharpening halos, JPEG).")
    shuffle_buffer: int = 32
    loss: LossParams = field(default_factory=LossParams)

    def __post_init__(self):
        check(self)

    def as_dict(self) -> dict:
        return asdict(self)
