"""Pictures of a recorded dataset's frames, for people to look at: the annotation page, the pipeline
report and the quickstart's contact sheet all draw them through `DatasetPictures`.

A dataset with cameras shows what its cameras recorded (decoded with LeRobot). A state-only dataset —
what the quick pipeline records — has no images, so its frames are rendered from their `sim_state` in
the simulation the dataset was recorded in (`meta/juicer_env.json`), at `RENDER_SIZE` whatever the
recorded observation size. Domain-randomized colours and lights are not part of `sim_state`: rendered
frames show the scene as the reset of the rebuilt env draws it.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from lerobot_juicer.envs.scene import CAMERAS

RENDER_SIZE = 224  # px, side of the frames rendered from `sim_state`


class DatasetPictures:
    """Every camera's image (uint8 HWC RGB) at any frame of `dataset`, recorded or rendered.

    Rendering happens on one private thread, because an OpenGL context works in one thread at a time and
    callers (the annotation server) ask from many.
    """

    def __init__(self, dataset, size: int = RENDER_SIZE):
        self.dataset = dataset
        self.size = size
        self.camera_keys = list(dataset.meta.camera_keys)
        if not self.camera_keys and "sim_state" not in dataset.features:
            raise ValueError(
                f"dataset {dataset.repo_id} at {dataset.root} has neither camera images nor `sim_state`: "
                "there is nothing to show"
            )
        self._env = None
        self._render_thread: ThreadPoolExecutor | None = None

    @property
    def rendered(self) -> bool:
        """True when the pictures are rendered from `sim_state` (the dataset has no cameras)."""
        return not self.camera_keys

    @property
    def cameras(self) -> list[str]:
        return [k.rsplit(".", 1)[-1] for k in self.camera_keys] if self.camera_keys else list(CAMERAS)

    def images(self, index: int) -> list[np.ndarray]:
        """One image per camera of the dataset's frame `index` (a global index, as `dataset[index]`)."""
        item = self.dataset[index]
        if self.camera_keys:
            return [to_uint8_hwc(item[key]) for key in self.camera_keys]
        return self.render_state(np.asarray(item["sim_state"], dtype=np.float64))

    def render_state(self, state: np.ndarray) -> list[np.ndarray]:
        """Every camera's view of one recorded simulation state, `size` pixels square."""
        if self._render_thread is None:
            self._render_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="juicer-render")
        return self._render_thread.submit(self._render, state).result()

    def episode_indices(self, episode: int) -> range:
        """Global frame indices of one episode."""
        row = self.dataset.meta.episodes[episode]
        return range(int(row["dataset_from_index"]), int(row["dataset_to_index"]))

    def contact_sheet(self, episode: int = 0, moments: int = 6) -> np.ndarray:
        """`moments` evenly spaced frames of an episode side by side, each its cameras stacked."""
        frames = self.episode_indices(episode)
        picks = np.linspace(0, len(frames) - 1, min(moments, len(frames))).round().astype(int)
        return tile([tile(self.images(frames[i]), axis=0) for i in picks], axis=1)

    def close(self) -> None:
        if self._render_thread is not None:
            if self._env is not None:
                self._render_thread.submit(self._env.close).result()
            self._render_thread.shutdown()
        self._env, self._render_thread = None, None

    def __enter__(self) -> DatasetPictures:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _render(self, state: np.ndarray) -> list[np.ndarray]:
        if self._env is None:
            from lerobot_juicer.datagen.dataset.env_sidecar import env_from_dataset

            # State observations: the reset renders nothing; only render_state draws.
            self._env = env_from_dataset(Path(self.dataset.root), obs_type="state")
            self._env.reset(seed=0)
        images = self._env.render_state(state, size=(self.size, self.size))
        return [images[c] for c in CAMERAS]


def to_uint8_hwc(image) -> np.ndarray:
    """LeRobot's CHW float image in [0, 1] → HWC uint8 RGB (grey cameras repeated to three channels)."""
    array = np.asarray(image, dtype=np.float32)
    array = np.clip(np.round(array * 255.0), 0, 255).astype(np.uint8).transpose(1, 2, 0)
    return np.repeat(array, 3, axis=2) if array.shape[2] == 1 else array[..., :3]


def tile(images: list[np.ndarray], axis: int) -> np.ndarray:
    """Images in a row (axis=1) or a column (axis=0), zero-padded to the largest along the other axis."""
    other = 1 - axis
    extent = max(im.shape[other] for im in images)
    pad = [(0, 0), (0, 0), (0, 0)]
    padded = []
    for im in images:
        pad[other] = (0, extent - im.shape[other])
        padded.append(np.pad(im, pad))
    return np.concatenate(padded, axis=axis)


def save_contact_sheet(dataset, path: Path, episode: int = 0, moments: int = 6) -> Path:
    """A PNG contact sheet of one episode (see `DatasetPictures.contact_sheet`)."""
    from PIL import Image

    with DatasetPictures(dataset) as pictures:
        Image.fromarray(pictures.contact_sheet(episode, moments)).save(path)
    return Path(path)
