import sys, csv, numpy as np
sys.path.insert(0,'/work/shared/peers')
import exrio
LUM=np.array([0.2126,0.7152,0.0722])
pre=sys.argv[1]
a=exrio.read_exr(f'/tmp/booth/{pre}-seed1.exr')@LUM; b=exrio.read_exr(f'/tmp/booth/{pre}-seed2.exr')@LUM
m=0.5*(a+b); eps=(0.01*m.mean())**2
rel=np.sqrt(((a-b)**2/(m**2+eps)).mean())
lit=m>0.05*m.mean(); differ=(np.abs(a-b)/np.maximum(m,1e-30)>0.5)&lit
print("luminance relRMSE between seeds %.2f%%, /sqrt2 %.2f%%; %d of %d lit pixels differ >50%%"%(100*rel,100*rel/np.sqrt(2),differ.sum(),lit.sum()))
for s in (1,2):
    est=[(float(r['seconds']),float(r['estimated_error'])) for r in csv.DictReader(open(f'/tmp/booth/{pre}-seed{s}.csv')) if r['estimated_error'] not in ('','inf')]
    jumps,worst=0,0
    for i,(t,e) in enumerate(est):
        past=[x for _,x in est[:i]]
        if len(past)>=5:
            med=float(np.median(past)); worst=max(worst,e/med); jumps+=e>2*med
    print(" seed %d: above 2x running median at %d of %d merges (worst %.2fx); final %.2f%%"%(s,jumps,len(est),worst,100*est[-1][1]))
