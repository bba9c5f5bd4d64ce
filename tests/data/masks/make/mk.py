# Draws the evaluation masks from hand-placed polygons (tests/data/masks/README.md).
# usage: mk.py spec.json CLIPKEY FRAME... -> OUT/mask.####.png (frames_dir holds f.####.png at the
#        working size, e.g. ffmpeg -i CLIP -vf scale=480:270 -start_number 1 frames/cone/f.%04d.png)
# spec: {CLIPKEY: {"frames_dir": DIR, "out": DIR, "frames": {"N": {
#   "roi": polygon [[x,y],...]  the funnel lies inside it,
#   "thr": T, "thr_rows": [a,b]  in rows a..b keep only pixels of mean RGB (0-255) below T,
#   "lo": L, "lo_rows": [a,b]    in rows a..b keep only pixels above L,
#   "add"/"sub": [polygon,...]   added / then removed by hand,
#   "top": row, "foot": row      nothing above / below}}}}
# then an opening (1) and closing (2), the largest connected part, holes filled.
# View a mask on its frame with ov.py FRAME OUT.png MASK [--crop x0,y0,x1,y1] [--scale S].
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
