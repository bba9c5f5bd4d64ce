# overlay: ov.py frame.png out.png [mask.png ...] [--crop x0,y0,x1,y1] [--scale S]
import sys
from PIL import Image, ImageDraw
import numpy as np
args=sys.argv[1:]; crop=None; scale=2
masks=[]
fr=args[0]; out=args[1]; rest=args[2:]
i=0
while i<len(rest):
    if rest[i]=='--crop': crop=[int(v) for v in rest[i+1].split(',')]; i+=2
    elif rest[i]=='--scale': scale=int(rest[i+1]); i+=2
    else: masks.append(rest[i]); i+=1
im=np.asarray(Image.open(fr).convert('RGB')).astype(np.float32)
cols=[(255,0,0),(0,255,255),(255,255,0)]
rgb=im.copy()
for k,m in enumerate(masks):
    M=np.asarray(Image.open(m).convert('L'))>127
    # outline = mask pixels with a non-mask 4-neighbour
    e=M.copy(); e[1:,:]&=M[:-1,:]; e[:-1,:]&=M[1:,:]; e[:,1:]&=M[:,:-1]; e[:,:-1]&=M[:,1:]
    edge=M&~e
    rgb[edge]=cols[k%3]
H,W=M.shape if masks else im.shape[:2]
x0,y0,x1,y1=crop if crop else (0,0,im.shape[1]-1,im.shape[0]-1)
sub=rgb[y0:y1+1,x0:x1+1].astype(np.uint8)
img=Image.fromarray(sub).resize(((x1-x0+1)*scale,(y1-y0+1)*scale),Image.NEAREST)
d=ImageDraw.Draw(img)
step=10 if (y1-y0)<150 else 20
for y in range((y0//step+1)*step,y1+1,step):
    yy=(y-y0)*scale; d.line([(0,yy),(8,yy)],fill=(255,255,0)); d.text((10,yy-5),str(y),fill=(255,255,0))
for x in range((x0//step+1)*step,x1+1,step*2):
    xx=(x-x0)*scale; d.line([(xx,0),(xx,8)],fill=(255,255,0)); d.text((xx-6,10),str(x),fill=(255,255,0))
img.save(out)
