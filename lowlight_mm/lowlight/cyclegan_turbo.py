"""Adapter for the official CycleGAN-Turbo day->night model (img2img-turbo).

CycleGAN-Turbo (G. Parmar, T. Park, S. Narasimhan, J.-Y. Zhu, "One-Step
Image Translation with Text-to-Image Models", 2024) is what the paper used to
make its low-light COCO twin. It needs the img2img-turbo source, the
``stabilityai/sd-turbo`` weights, the ``day2night.pkl`` LoRA checkpoint and a
GPU; its README gives 0.29 s per image on an A6000. The model was trained on
BDD100K driving scenes, so COCO is outside its domain.

This module drives the user's own checkout; nothing is downloaded (the hub is
switched to offline mode and every ``from_pretrained("stabilityai/sd-turbo")``
of the checkout's modules, ``model.py``'s scheduler load included, is
redirected to the local copy). It follows the repository's ``src/inference_unpaired.py``:
resize to 512x512 with Lanczos, ``ToTensor``, ``Normalize([0.5], [0.5])``,
``model(x_t, direction='a2b', caption='driving in the night')`` (one
caption per image of a batch), then
``output * 0.5 + 0.5`` back to 8 bits and a Lanczos resize to the original
size, so annotations stay valid. Batches run on the GPU, optionally in fp16.

Only the adapter logic has been exercised: the tests drive it with a stand-in
checkout of the same layout and call interface (``cyclegan_turbo.py``
importing ``make_1step_sched`` from ``model.py``, ``CycleGAN_Turbo(
pretrained_name=None, pretrained_path=...)`` and ``model(x_t, direction=...,
caption=...)``), as in img2img-turbo's current ``src/``. The real model has not
been run here (no weights, no GPU).
"""
import importlib
import importlib.util
import inspect
import os
import os.path as osp
import sys

import numpy as np

from ..utils.cli import InputError

__all__ = ['CycleGANTurboTranslator', 'MissingCycleGANTurboError']

SD_TURBO_HUB_NAME = 'stabilityai/sd-turbo'
# Every subfolder img2img-turbo loads: the tokenizer, text encoder, VAE and
# UNet in src/cyclegan_turbo.py, the scheduler in src/model.py's
# make_1step_sched().
SD_TURBO_SUBFOLDERS = ('tokenizer', 'text_encoder', 'vae', 'unet', 'scheduler')


class MissingCycleGANTurboError(InputError, RuntimeError):
    """Something CycleGAN-Turbo needs is not installed or not on disk.

    An :class:`~lowlight_mm.utils.cli.InputError` (the user's paths or
    installation), so a tool reports it as one line and exit code 2.
    """


class _LocalPretrained:
    """Wraps a ``from_pretrained`` class so the hub name maps to a local dir.

    img2img-turbo hard-codes ``from_pretrained("stabilityai/sd-turbo", ...)``
    in several modules; swapping these names in its module namespaces points
    it at the user's copy without editing their checkout.
    """

    def __init__(self, cls, local_dir):
        self._cls, self._local_dir = cls, local_dir

    def from_pretrained(self, *args, **kwargs):
        key = 'pretrained_model_name_or_path'
        if args and args[0] == SD_TURBO_HUB_NAME:
            args = (self._local_dir, ) + args[1:]
        elif kwargs.get(key) == SD_TURBO_HUB_NAME:
            kwargs[key] = self._local_dir
        return self._cls.from_pretrained(*args, **kwargs)

    def __getattr__(self, item):
        return getattr(self._cls, item)


def _redirect_hub_loads(src, local_dir):
    """Point every ``from_pretrained`` class of the checkout at ``local_dir``.

    Upstream makes hub loads in more than one module (``cyclegan_turbo.py``
    loads the tokenizer, text encoder, VAE and UNet; ``model.py``'s
    ``make_1step_sched()``, imported by name, loads the scheduler through
    model.py's own ``DDPMScheduler``), so every imported module whose file
    lies under ``src`` gets its names wrapped, not only ``cyclegan_turbo``.

    Returns:
        list[str]: ``module.name`` of every wrapped class.
    """
    root = osp.realpath(src) + os.sep
    wrapped = []
    for mod_name, mod in list(sys.modules.items()):
        path = getattr(mod, '__file__', None)
        if not path or not osp.realpath(path).startswith(root):
            continue
        for name, obj in list(vars(mod).items()):
            if isinstance(obj, _LocalPretrained):  # an earlier load's: this load's dir now
                obj = obj._cls
            elif not isinstance(obj, type):
                continue
            if callable(getattr(obj, 'from_pretrained', None)):
                setattr(mod, name, _LocalPretrained(obj, local_dir))
                wrapped.append(f'{mod_name}.{name}')
    return wrapped


def _have_package(name):
    return importlib.util.find_spec(name) is not None


def _require(cond, message):
    if not cond:
        raise MissingCycleGANTurboError(message)


def load_official_model(repo, sd_turbo, checkpoint, device='cuda'):
    """Build img2img-turbo's ``CycleGAN_Turbo`` from local files only.

    Args:
        repo (str): img2img-turbo checkout (holds ``src/cyclegan_turbo.py``).
        sd_turbo (str): local sd-turbo snapshot with ``tokenizer/``,
            ``text_encoder/``, ``vae/``, ``unet/`` and ``scheduler/``.
        checkpoint (str): ``day2night.pkl``.
        device (str): where the model must run; img2img-turbo needs CUDA.

    Returns:
        torch.nn.Module: the model, in eval mode.

    Raises:
        MissingCycleGANTurboError: with one line saying what is missing.
    """
    src = osp.join(repo or '', 'src')
    _require(repo and osp.isfile(osp.join(src, 'cyclegan_turbo.py')),
             f'CycleGAN-Turbo: no img2img-turbo checkout at {repo!r}; clone '
             'https://github.com/GaParmar/img2img-turbo and pass its path')
    missing = [s for s in SD_TURBO_SUBFOLDERS
               if not (sd_turbo and osp.isdir(osp.join(sd_turbo, s)))]
    _require(not missing,
             f'CycleGAN-Turbo: {sd_turbo!r} is not a local sd-turbo snapshot '
             f'(no {", ".join(repr(m + "/") for m in missing)}; needs '
             f'{", ".join(SD_TURBO_SUBFOLDERS)}); download '
             f'{SD_TURBO_HUB_NAME} from the Hugging Face hub')
    _require(checkpoint and osp.isfile(checkpoint),
             f'CycleGAN-Turbo: checkpoint {checkpoint!r} not found; download '
             'day2night.pkl (https://www.cs.cmu.edu/~img2img-turbo/models/'
             'day2night.pkl)')
    for pkg in ('diffusers', 'transformers', 'peft'):
        _require(_have_package(pkg),
                 f'CycleGAN-Turbo: python package {pkg!r} is missing; install '
                 "img2img-turbo's requirements (pip install -r "
                 f'{osp.join(repo, "requirements.txt")})')
    import torch
    _require(not str(device).startswith('cuda') or torch.cuda.is_available(),
             'CycleGAN-Turbo: CUDA is not available; img2img-turbo runs only '
             'on a CUDA GPU')
    loaded = getattr(sys.modules.get('cyclegan_turbo'), '__file__', None)
    _require(loaded is None or osp.realpath(osp.dirname(loaded)) == osp.realpath(src),
             f'CycleGAN-Turbo: this process already imported img2img-turbo from '
             f'{osp.dirname(str(loaded))}; a second checkout ({src}) cannot be loaded '
             'beside it (their modules share names): use one checkout per process')
    os.environ.setdefault('HF_HUB_OFFLINE', '1')  # never reach the hub
    if src not in sys.path:
        sys.path.insert(0, src)
    mod = importlib.import_module('cyclegan_turbo')
    _redirect_hub_loads(src, sd_turbo)
    cls = mod.CycleGAN_Turbo
    _require('pretrained_path' in inspect.signature(cls.__init__).parameters,
             f'CycleGAN-Turbo: the checkout at {repo} is too old (its '
             'CycleGAN_Turbo has no pretrained_path argument); git pull it')
    model = cls(pretrained_name=None, pretrained_path=checkpoint)
    model.eval()
    return model


class CycleGANTurboTranslator:
    """Day->night translation of whole images, batched, geometry preserved.

    Args:
        repo (str, optional): img2img-turbo checkout.
        sd_turbo (str, optional): local sd-turbo snapshot directory.
        checkpoint (str, optional): ``day2night.pkl``.
        model (torch.nn.Module, optional): a ready model with the
            ``model(x_t, direction=..., caption=...)`` interface; when given,
            ``repo``/``sd_turbo``/``checkpoint`` are not used.
        device (str): 'cuda' (the official code needs it) or 'cpu'.
        fp16 (bool): run in half precision, as ``inference_unpaired.py
            --use_fp16``.
        batch_size (int): images per forward pass.
        caption (str): the text prompt of the day2night model.
        direction (str): 'a2b' is day->night.
        size (int): the square side the model works at (512).
        seed (int): seeds torch before each batch (the VAE samples its
            latent), so a run is repeatable for the same batching.
        channel_order (str): 'rgb' or 'bgr', of the images passed in.
    """

    def __init__(self, repo=None, sd_turbo=None, checkpoint=None, model=None,
                 device='cuda', fp16=False, batch_size=4,
                 caption='driving in the night', direction='a2b', size=512,
                 seed=0, channel_order='rgb'):
        if batch_size < 1:
            raise ValueError(f'batch_size must be >= 1, got {batch_size}')
        if channel_order not in ('rgb', 'bgr'):
            raise ValueError("channel_order must be 'rgb' or 'bgr', got "
                             f'{channel_order!r}')
        import torch
        self.device = torch.device(device)
        if model is None:
            model = load_official_model(repo, sd_turbo, checkpoint, device)
        self.model = model
        self.fp16 = bool(fp16)
        if self.fp16:
            self.model.half()
        self.batch_size = int(batch_size)
        self.caption, self.direction = caption, direction
        self.size, self.seed = int(size), int(seed)
        self.channel_order = channel_order

    @staticmethod
    def settings_of(fp16=False, batch_size=4, caption='driving in the night',
                    direction='a2b', size=512, seed=0, **_):
        """:meth:`describe` of a translator built with these arguments,
        without building it (the others, paths and device, do not change
        the output)."""
        return dict(backend='cyclegan_turbo', caption=caption,
                    direction=direction, size=int(size), fp16=bool(fp16),
                    batch_size=int(batch_size), seed=int(seed))

    def describe(self):
        """The settings to record next to the outputs (JSON-serialisable)."""
        return self.settings_of(self.fp16, self.batch_size, self.caption,
                                self.direction, self.size, self.seed)

    def _to_input(self, img):
        from PIL import Image
        rgb = img[..., ::-1] if self.channel_order == 'bgr' else img
        pil = Image.fromarray(np.ascontiguousarray(rgb))
        pil = pil.resize((self.size, self.size), Image.LANCZOS)
        x = np.asarray(pil, dtype=np.float32) / 255.0
        return x.transpose(2, 0, 1) * 2.0 - 1.0  # Normalize([0.5], [0.5])

    def _from_output(self, y, shape):
        from PIL import Image
        # ToPILImage(): mul(255) then a truncating byte() cast.
        y = np.clip(y * 0.5 + 0.5, 0.0, 1.0)
        u8 = (y.transpose(1, 2, 0) * 255.0).astype(np.uint8)
        h, w = shape[:2]
        out = np.asarray(Image.fromarray(u8).resize((w, h), Image.LANCZOS))
        if self.channel_order == 'bgr':
            out = out[..., ::-1]
        return np.ascontiguousarray(out)

    def __call__(self, images):
        """Translate images.

        Args:
            images (list[np.ndarray]): (H_i, W_i, 3) uint8 images, any sizes.

        Returns:
            list[np.ndarray]: (H_i, W_i, 3) uint8 night images.

        Raises:
            ValueError: an input is not (H, W, 3) uint8, or the model returned
                a wrongly shaped batch.
        """
        import torch
        for i, img in enumerate(images):
            if not (isinstance(img, np.ndarray) and img.ndim == 3
                    and img.shape[2] == 3 and img.dtype == np.uint8):
                raise ValueError(f'CycleGANTurboTranslator: image {i} must be '
                                 '(H, W, 3) uint8, got '
                                 f'{getattr(img, "shape", type(img))} '
                                 f'{getattr(img, "dtype", "")}')
        outs = []
        for start in range(0, len(images), self.batch_size):
            chunk = images[start:start + self.batch_size]
            x = torch.from_numpy(np.stack([self._to_input(im) for im in chunk]))
            x = x.to(self.device)
            if self.fp16:
                x = x.half()
            torch.manual_seed(self.seed + start)
            with torch.no_grad():
                # One caption per image: the text embedding must match the
                # batch (img2img-turbo's training repeats it the same way).
                y = self.model(x, direction=self.direction,
                               caption=[self.caption] * len(chunk))
            expected = (len(chunk), 3, self.size, self.size)
            if tuple(y.shape) != expected:
                raise ValueError('CycleGAN-Turbo returned a batch of shape '
                                 f'{tuple(y.shape)}; expected {expected}')
            y = y.float().cpu().numpy()
            for im, yi in zip(chunk, y):
                out = self._from_output(yi, im.shape)
                if out.shape != im.shape:  # annotations rely on it
                    raise ValueError(f'CycleGAN-Turbo output {out.shape} does '
                                     f'not match its input {im.shape}')
                outs.append(out)
        return outs
