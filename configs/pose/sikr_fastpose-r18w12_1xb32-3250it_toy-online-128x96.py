# The model zoo's M_b (checkpoints/, docs/model_zoo.md): the demo's M_b
# recipe, sikr_fastpose-r18w12_toy-online-128x96.py, at five times its
# iterations. The demo's recipe is limited by steps, not by what the model
# can learn (two and three times its iterations took the toy-day AP from 0.329
# to 0.458 and 0.488, docs/demo.md); this one is trained once and published,
# so it does not have to fit the demo's ten minutes.
_base_ = ['./sikr_fastpose-r18w12_toy-online-128x96.py']

# A config's variables are evaluated where they are written: everything the
# base derived from its max_iters is restated here.
max_iters = 3250
train_cfg = dict(max_iters=max_iters, val_interval=max_iters)
param_scheduler = [
    dict(type='LinearLR', begin=0, end=50, start_factor=0.01, by_epoch=False),
    dict(type='CosineAnnealingLR', begin=0, end=max_iters, T_max=max_iters,
         eta_min=1e-5, by_epoch=False),
]
default_hooks = dict(checkpoint=dict(interval=max_iters))
train_dataloader = dict(dataset=dict(num_samples=max_iters * _base_.batch_size))
