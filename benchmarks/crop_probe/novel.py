import sys, numpy as np
sys.path.insert(0, '/tmp/probe')
from feat import crop, feats
from pathlib import Path
from objects.meshes import load_dir
from objects.scene import SceneConfig
from demo.session import DemoSession
objs = load_dir(Path('benchmarks/novel'), report=None)
named = [o for o in objs if o.category]; nameless = [o for o in objs if not o.category]
crops, labels, names = [], [], []
for o in objs:
    for seed in range(6):
        for cfg in [SceneConfig('single', meshes=(o,), split='unseen'), SceneConfig('clutter', n_objects=5, meshes=(o,), split='unseen')]:
            with DemoSession(cfg, seed, report=None) as s:
                f = s.capture()
                for b in s.scene.objects:
                    if b.mesh != o.name and cfg.kind == 'single': continue
                    m = f.seg == s.sim.body_id(b.name)
                    c = crop(f.rgb, m)
                    if c is not None: crops.append(c); labels.append(b.category or '-'); names.append(b.mesh or b.name)
np.savez('/tmp/probe/novel', f=feats(crops), l=np.array(labels), n=np.array(names))
print(len(labels))
