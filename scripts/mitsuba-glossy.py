#!/usr/bin/env python3
"""Renders scenes/glossy/ with Mitsuba 3 (spectral path tracer) and compares its means with
imphoton renders of the same scene, region by region, within both renders' noise.

Run from the project root with the peers' virtual environment (../shared/peers/README.md):

  ./target/release/imphoton render scenes/glossy/scene.toml --spp 512 --seed 1 --out /tmp/g1.exr
  ./target/release/imphoton render scenes/glossy/scene.toml --spp 512 --seed 2 --out /tmp/g2.exr
  ~/.cache/imphoton-peers-venv/bin/python scripts/mitsuba-glossy.py --spp 1024 /tmp/g1.exr /tmp/g2.exr

Mitsuba's scene is built from the same files: each OBJ object loaded on its own, the MTL Phong
rule written as a `blendbsdf` of `diffuse` and `roughconductor` (material "none"): with weight
w = Ks/(Kd + Ks), (1 − w)·diffuse(Kd/(1 − w)) + w·roughconductor(Ks/w, alpha) is exactly
Kd/π + Ks·GGX; the scene file's rough_conductor and rough_dielectric as `roughconductor`
(material "Al"/"Au": the same measured tables) and `roughdielectric`, all GGX with visible-normal
sampling. Two independent Mitsuba halves and the imphoton renders given give each side's noise;
the table prints every region's means and their difference in standard errors.
"""
import argparse, math, os, sys, tempfile, time, tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, '..'))
sys.path.insert(0, os.path.normpath(os.path.join(ROOT, '..', 'shared', 'peers')))
import exrio  # noqa: E402

SCENE = os.path.join(ROOT, 'scenes', 'glossy')
_LLVM19 = '/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1'
if 'DRJIT_LIBLLVM_PATH' not in os.environ and os.path.exists(_LLVM19):
    os.environ['DRJIT_LIBLLVM_PATH'] = _LLVM19


def read_obj(path):
    verts, objs, cur = [], {}, None
    for line in open(path):
        t = line.split()
        if not t or t[0].startswith('#'):
            continue
        if t[0] == 'v':
            verts.append(tuple(float(x) for x in t[1:4]))
        elif t[0] == 'o':
            cur = objs.setdefault(t[1], {'material': None, 'tris': []})
        elif t[0] == 'usemtl':
            cur['material'] = t[1]
        elif t[0] == 'f':
            idx = [int(x.split('/')[0]) - 1 for x in t[1:]]
            for k in range(1, len(idx) - 1):
                cur['tris'].append((verts[idx[0]], verts[idx[k]], verts[idx[k + 1]]))
    return objs


def read_mtl(path):
    mats, cur = {}, None
    for line in open(path):
        t = line.split()
        if not t or t[0].startswith('#'):
            continue
        if t[0] == 'newmtl':
            cur = mats.setdefault(t[1], {})
        else:
            cur[t[0]] = [float(x) for x in t[1:]]
    return mats


def phong_bsdf(m):
    """The MTL Phong rule as a Mitsuba blend (grey Kd, Ks)."""
    kd, ks = m['Kd'][0], m['Ks'][0]
    s = max(1.0, kd + ks)
    kd, ks = kd / s, ks / s
    alpha = math.sqrt(2.0 / (m.get('Ns', [0.0])[0] + 2.0))
    w = ks / (kd + ks)
    return {'type': 'blendbsdf', 'weight': w,
            'bsdf_0': {'type': 'diffuse', 'reflectance': {'type': 'uniform', 'value': kd / (1 - w)}},
            'bsdf_1': {'type': 'roughconductor', 'distribution': 'ggx', 'alpha': alpha,
                       'material': 'none',
                       'specular_reflectance': {'type': 'uniform', 'value': ks / w}}}


def scene_dict(mi, meshdir, res, max_depth, rr_depth):
    toml = tomllib.load(open(os.path.join(SCENE, 'scene.toml'), 'rb'))
    objs = read_obj(os.path.join(SCENE, 'glossy.obj'))
    mtl = read_mtl(os.path.join(SCENE, 'glossy.mtl'))
    cam = toml['camera']
    d = {'type': 'scene',
         'integrator': {'type': 'path', 'max_depth': max_depth, 'rr_depth': rr_depth},
         'sensor': {'type': 'perspective', 'fov': cam['fov_deg'], 'fov_axis': 'smaller',
                    'to_world': mi.ScalarTransform4f().look_at(origin=cam['position'],
                                                              target=cam['look_at'], up=[0, 1, 0]),
                    'sampler': {'type': 'independent'},
                    'film': {'type': 'hdrfilm', 'width': res, 'height': res, 'pixel_format': 'rgb',
                             'component_format': 'float32', 'rfilter': {'type': 'box'}}}}
    for name, o in objs.items():
        p = os.path.join(meshdir, name + '.obj')
        with open(p, 'w') as f:
            for t in o['tris']:
                for v in t:
                    f.write('v %r %r %r\n' % v)
            for i in range(len(o['tris'])):
                f.write('f %d %d %d\n' % (3 * i + 1, 3 * i + 2, 3 * i + 3))
        mname = o['material']
        table = toml.get('material', {}).get(mname)
        shape = {'type': 'obj', 'filename': p, 'face_normals': True}
        if table and table['type'] == 'rough_conductor':
            shape['bsdf'] = {'type': 'roughconductor', 'distribution': 'ggx',
                             'alpha': table['roughness'], 'material': table['conductor']}
        elif table and table['type'] == 'rough_dielectric':
            shape['bsdf'] = {'type': 'roughdielectric', 'distribution': 'ggx',
                             'alpha': table['roughness'], 'int_ior': table['ior'], 'ext_ior': 1.0}
        elif table and table['type'] == 'black':
            shape['bsdf'] = {'type': 'diffuse', 'reflectance': {'type': 'uniform', 'value': 0.0}}
            shape['emitter'] = {'type': 'area',
                                'radiance': {'type': 'uniform', 'value': float(table['emission'])}}
        elif 'Ks' in mtl[mname] and mtl[mname]['Ks'][0] > 0:
            shape['bsdf'] = phong_bsdf(mtl[mname])
        else:
            shape['bsdf'] = {'type': 'diffuse',
                             'reflectance': {'type': 'uniform', 'value': mtl[mname]['Kd'][0]}}
        d[name] = shape
    return d


def luminance(img):
    return img @ np.array([0.2126, 0.7152, 0.0722])


def region_means(y, grid):
    h, w = y.shape
    return np.array([[y[j * h // grid:(j + 1) * h // grid, i * w // grid:(i + 1) * w // grid].mean()
                      for i in range(grid)] for j in range(grid)])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('imphoton', nargs='*', help='independent imphoton EXR renders of scenes/glossy (two or more)')
    ap.add_argument('--spp', type=int, default=1024, help='Mitsuba samples per pixel (over two halves)')
    ap.add_argument('--variant', default='llvm_ad_spectral')
    ap.add_argument('--threads', type=int, default=2)
    ap.add_argument('--grid', type=int, default=4, help='regions per image side')
    ap.add_argument('--out', default=os.path.join(tempfile.gettempdir(), 'mitsuba-glossy.exr'))
    ap.add_argument('--reuse', action='store_true', help="compare against the halves a previous run saved beside --out")
    a = ap.parse_args()
    half_paths = [a.out.replace('.exr', '.half%d.exr' % h) for h in range(2)]
    res = tomllib.load(open(os.path.join(SCENE, 'scene.toml'), 'rb'))['camera']['resolution'][0]
    if a.reuse:
        halves = [exrio.read_exr(p) for p in half_paths]
    else:
        import drjit as dr
        import mitsuba as mi
        mi.set_variant(a.variant)
        dr.set_thread_count(a.threads)
        scene = mi.load_dict(scene_dict(mi, tempfile.mkdtemp(prefix='mi_glossy_'), res, 64, 5))
        halves, t0 = [], time.perf_counter()
        for half in range(2):
            acc, chunk = 0.0, 32
            for c in range(a.spp // 2 // chunk):
                seed = dr.opaque(mi.UInt32, half * 100003 + c) if a.variant.startswith('llvm') else half * 100003 + c
                acc = acc + np.array(mi.render(scene, spp=chunk, seed=seed), dtype=np.float64)
            halves.append(acc / (a.spp // 2 // chunk))
            exrio.write_exr(half_paths[half], halves[-1])
        wall = time.perf_counter() - t0
        print('Mitsuba %s %s, %d spp in %.1f s -> %s' % (mi.__version__, a.variant, a.spp, wall, a.out))
    mitsuba = 0.5 * (halves[0] + halves[1])
    exrio.write_exr(a.out, mitsuba, {'spp': a.spp})
    if len(a.imphoton) < 2:
        print('give two or more imphoton renders to compare')
        return
    ours = [exrio.read_exr(p) for p in a.imphoton]

    g = a.grid
    m_half = [region_means(luminance(h_), g) for h_ in halves]
    m_mean = 0.5 * (m_half[0] + m_half[1])
    m_se = np.abs(m_half[0] - m_half[1]) / 2  # std error of the mean of two halves
    o_reg = np.array([region_means(luminance(x), g) for x in ours])
    o_mean = o_reg.mean(0)
    o_se = o_reg.std(0, ddof=1) / math.sqrt(len(ours))
    # One region's difference of two halves estimates its noise poorly; pool the relative noise
    # over regions for a steadier per-region standard error.
    rel_m = math.sqrt(np.mean((m_se / m_mean) ** 2))
    rel_o = math.sqrt(np.mean((o_se / o_mean) ** 2))
    print('region   mitsuba     imphoton    diff     diff/sigma')
    worst = 0.0
    for j in range(g):
        for i in range(g):
            se = math.hypot(rel_m * m_mean[j, i], rel_o * o_mean[j, i])
            z = (o_mean[j, i] - m_mean[j, i]) / se
            worst = max(worst, abs(z))
            print('(%d,%d)   %.5f     %.5f     %+.2f%%   %+.2f' % (
                i, j, m_mean[j, i], o_mean[j, i], 100 * (o_mean[j, i] / m_mean[j, i] - 1), z))
    ym, yo = luminance(mitsuba).mean(), np.mean([luminance(x).mean() for x in ours])
    se_img = math.hypot(abs(luminance(halves[0]).mean() - luminance(halves[1]).mean()) / 2,
                        np.std([luminance(x).mean() for x in ours], ddof=1) / math.sqrt(len(ours)))
    print('image    %.5f     %.5f     %+.2f%%   %+.2f   (noise: Mitsuba %.2f%%, imphoton %.2f%% per region)' % (
        ym, yo, 100 * (yo / ym - 1), (yo - ym) / se_img, 100 * rel_m, 100 * rel_o))
    print('largest |diff/sigma| over %d regions: %.2f' % (g * g, worst))


if __name__ == '__main__':
    main()
