"""Training-loop pieces shared by pose and action configs."""
from .hooks import ChannelsLastHook
from .optim_wrappers import BF16OptimWrapper

__all__ = ['BF16OptimWrapper', 'ChannelsLastHook']
