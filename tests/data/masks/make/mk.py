# mk.py spec.json clipkey frame  -> writes masks/<clip>/mask.####.png and ov/<clip>_####.png (+crop)
# spec: {clipkey: {"dir":..., "frames": {"N": {"roi":[[x,y],...], "thr":T, "thr_rows":[a,b],
#         "add":[[...]], "sub":[[...]], "seed_src": "path or null", "top": row, "foot": row}}}}
import sys, json
import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage as ndi
spec=json.load(open(sys.argv[1])); key=sys.argv[2]; frames=sys.argv[3:]
C=spec[key]
for fs in frames:
    n=int(fs); F=C["frames"][fs]
    im=np.asarray(Image.open(C["frames_dir"]+"/f.%04d.png"%n).convert('RGB')).astype(np.float32)
    H,W=im.shape[:2]; lum=im.mean(axis=2)
    def poly(p):
        m=Image.new('L',(W,H),0); ImageDraw.Draw(m).polygon([tuple(v) for v in p],fill=255,outline=255)
        return np.asarray(m)>0
    M=np.zeros((H,W),bool)
    if "roi" in F:
        R=poly(F["roi"])
        if "thr" in F:
            a,b=F.get("thr_rows",[0,H-1]); rows=np.zeros((H,W),bool); rows[a:b+1,:]=True
            M=R & (~rows | (lum<F["thr"]))
        else: M=R
        if "lo" in F:
            a,b=F["lo_rows"]; rows=np.zeros((H,W),bool); rows[a:b+1,:]=True
            M&= ~rows | (lum>F["lo"])
    for p in F.get("add",[]): M|=poly(p)
    for p in F.get("sub",[]): M&=~poly(p)
    M=ndi.binary_opening(M,iterations=1); M=ndi.binary_closing(M,iterations=2)
    lab,k=ndi.label(M)
    if k>1:
        sz=ndi.sum(M,lab,range(1,k+1)); M=lab==(1+int(np.argmax(sz)))
    M=ndi.binary_fill_holes(M)
    if "top" in F: M[:F["top"],:]=False
    if "foot" in F: M[F["foot"]+1:,:]=False
    out=C["out"]+"/mask.%04d.png"%n
    Image.fromarray((M*255).astype(np.uint8)).save(out)
    ys=np.where(M.any(axis=1))[0]
    print(key,n,"area",int(M.sum()),"top",ys.min(),"foot",ys.max())
