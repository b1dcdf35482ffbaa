import csv,sys,math,glob
def one(f,target=0.05):
    rows=[r for r in csv.DictReader(open(f))]
    pts=[(float(r['seconds']),float(r['true_error']),int(r['phases'])) for r in rows]
    for i,(t,e,p) in enumerate(pts):
        if e<=target:
            if i==0: tc=t
            else:
                t0,e0,_=pts[i-1]
                a=(math.log(target)-math.log(e0))/(math.log(e)-math.log(e0))
                tc=math.exp(math.log(t0)+a*(math.log(t)-math.log(t0)))
            break
    else: return None
    return pts[-1][0]/tc, pts[-1][1], pts[-1][2], pts[-1][0]
for tag in sys.argv[1:]:
    rs=[]
    for f in sorted(glob.glob(f'/tmp/halt/{tag}-*.csv')):
        r=one(f)
        if r: rs.append(r)
    rat=[r[0] for r in rs]
    print(tag, ' '.join('%.2f'%x for x in rat), 'median %.2f'%sorted(rat)[len(rat)//2] if rat else '', 'within1.3: %d/%d'%(sum(x<=1.3 for x in rat),len(rat)), 'true', ' '.join('%.2f'%(100*r[1]) for r in rs), 'stop', ' '.join('%.1f'%r[3] for r in rs))
