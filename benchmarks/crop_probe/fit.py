import numpy as np, torch, collections
torch.manual_seed(0)
L = lambda n: np.load(f'/tmp/probe/{n}.npz')
par = [L('cgnet_v3_first1500'), L('cgnet_aim')]; lib = L('cgnet_libero'); te = L('cgnet_v3_test'); nv = L('novel')
def fit(sets):
    X = np.concatenate([s['f'] for s in sets]); y = np.concatenate([s['l'] for s in sets])
    cls = sorted(set(y)); idx = {c: i for i, c in enumerate(cls)}
    mu, sd = X.mean(0), X.std(0) + 1e-6
    Xt = torch.tensor((X - mu) / sd, dtype=torch.float32); yt = torch.tensor([idx[c] for c in y])
    W = torch.nn.Linear(X.shape[1], len(cls)); opt = torch.optim.Adam(W.parameters(), 1e-3, weight_decay=1e-4)
    for ep in range(60):
        perm = torch.randperm(len(yt))
        for i in range(0, len(yt), 256):
            b = perm[i:i+256]; opt.zero_grad()
            torch.nn.functional.cross_entropy(W(Xt[b]), yt[b]).backward(); opt.step()
    def pred(F):
        with torch.no_grad(): return [cls[i] for i in W(torch.tensor((F - mu) / sd, dtype=torch.float32)).argmax(1)]
    return pred
for name, sets in [('parametric', par), ('parametric+libero', par + [lib])]:
    p = fit(sets)
    pt = p(te['f']); acc = np.mean([a == b for a, b in zip(pt, te['l'])])
    pn = p(nv['f'])
    per = collections.defaultdict(list)
    for a, b, n in zip(pn, nv['l'], nv['n']):
        if n.startswith(('rs_', 'pb_', 'blob')): per[n[:9]].append(a)
    print(name, 'test-split crops acc', round(acc, 3))
    for n, v in sorted(per.items()): print('  ', n, collections.Counter(v).most_common(4))
