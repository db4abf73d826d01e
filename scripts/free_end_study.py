"""The free end of M's line correction in 1-D, checked apart from the code (docs/join2d.md section 16).

A free chain of 1200 atoms (K = m = a = 1, Verlet) and M on its 3-atom cell means (the base chain
plus the rational line correction fitted as in src/coupling/dispersion.rs), a left-moving packet
reflected at the free end, for kh = 0.5, 1.0, 1.36, 1.8: the relative L2 error of M's cell-mean
field after the reflection with the ends cut, mirrored, and on a periodic domain (no end).
Run: .venv/bin/python scripts/free_end_study.py (under 3 minutes, numpy only).
"""
import numpy as np, sys, time
np.set_printoptions(linewidth=150)
# units K=m=a=1 ; n=3, h=3, coarse mass 3, coarse springs 1/3
n=3
w=lambda X: 2*(1-np.cos(X))
# ---- fit ----
X=np.linspace(0,3,801)[1:]
W=w(X); T=n**2*w(X/n)
A=np.column_stack([W**2/T, W**3/T, -W, -W**2]); rhs=1-W/T
a2,a3,b1,b2=np.linalg.lstsq(A,rhs,rcond=None)[0]
al=a2-b1; be=a3-b2
g=lambda W: W+W**2*(al+be*W)/(1+b1*W+b2*W**2)
print("a2,a3,b1,b2 =",a2,a3,b1,b2," alpha,beta =",al,be)
Xc=np.linspace(1e-3,np.pi,2000); Wc=w(Xc); Tc=n**2*w(Xc/n); Gc=g(Wc)
for Xm in (1.0,1.36,1.8,2.5,3.0,np.pi):
    m=Xc<=Xm
    print(f"X<={Xm:.2f}: max|g-T|/9 (omega^2 abs err) = {np.max(np.abs(Gc-Tc)[m])/9:.2e}, max rel = {np.max(np.abs(Gc/Tc-1)[m]):.2e}")
ww=np.linspace(0,4,4001)
print("Q(w)=1+b1w+b2w^2 min on [0,4]:",(1+b1*ww+b2*ww**2).min(), " g monotone on [0,4]:",np.all(np.diff(g(ww))>0), " g(4)=",g(4.0))

# ---- coarse operators (stiffness S, M*udd = -S u, M=3) ----
def lap_neu(N):
    D=np.diag(-2.0*np.ones(N))+np.diag(np.ones(N-1),1)+np.diag(np.ones(N-1),-1)
    D[0,0]=-1; D[-1,-1]=-1; return D
def lap_std_rows(N):  # rows 1..N-2 of standard 2nd difference
    D=np.zeros((N-2,N))
    for r in range(N-2): D[r,r:r+3]=[1,-2,1]
    return D
def lap_per(N):
    D=np.diag(-2.0*np.ones(N))+np.diag(np.ones(N-1),1)+np.diag(np.ones(N-1),-1)
    D[0,-1]=D[-1,0]=1; return D
def Rmat(L):
    I=np.eye(len(L)); return np.linalg.solve(I+b1*L+b2*L@L, al*I+be*L)
def S_of(N,kind):
    if kind=='per':
        D=lap_per(N); base=-D/3; L=-D
        return base+D.T@Rmat(L)@D/3
    if kind=='per_base': return -lap_per(N)/3
    DN=lap_neu(N); base=-DN/3
    if kind=='base': return base
    if kind=='mirror':
        L=-DN; return base+DN.T@Rmat(L)@DN/3      # d = DN u : d0=u1-u0 ; L end diag 1
    if kind=='cut':
        Dc=lap_std_rows(N); L=-lap_std_rows(N)[:,1:-1]  # tridiag(-1,2,-1), end diag 2
        return base+Dc.T@Rmat(L)@Dc/3
# check S symmetric & mirror == even restriction of periodic 2N
N=40
Sm=S_of(N,'mirror'); Sp=S_of(2*N,'per')
u=np.random.default_rng(0).standard_normal(N); ue=np.concatenate([u[::-1],u])
print("mirror vs even-restricted periodic(2N) operator: max diff",np.abs(Sm@u-(Sp@ue)[N:]).max(), " |Sm-Sm^T|",np.abs(Sm-Sm.T).max())
Sc=S_of(N,'cut'); print("cut vs even-restricted periodic(2N):",np.abs(Sc@u-(Sp@ue)[N:]).max())
# atoms: free chain vs even extension
def fat_free(u):
    f=np.empty_like(u); f[1:-1]=u[2:]-2*u[1:-1]+u[:-2]; f[0]=u[1]-u[0]; f[-1]=u[-2]-u[-1]; return f
def fat_per(u): return np.roll(u,1)-2*u+np.roll(u,-1)
ua=np.random.default_rng(1).standard_normal(3*N); uae=np.concatenate([ua[::-1],ua])
print("atoms free vs even-restricted periodic:",np.abs(fat_free(ua)-fat_per(uae)[3*N:]).max())
cm=lambda u: u.reshape(-1,3).mean(1)
print("cell means of even ext are even:",np.abs(cm(uae)[:N][::-1]-cm(uae)[N:]).max())

# ---- experiment ----
import os
Nc=400; Na=3*Nc; dt=float(os.environ.get('DT','0.02')); x0=500.0
KLIST=[float(x) for x in os.environ.get('KLIST','0.5,1.0,1.36,1.8').split(',')]
xa=np.arange(Na,dtype=float)
def packet(k):
    s=6/k
    u=np.exp(-(xa-x0)**2/(2*s*s))*np.cos(k*(xa-x0))
    q=2*np.pi*np.fft.fftfreq(Na); om=2*np.abs(np.sin(q/2))
    v=np.real(np.fft.ifft(1j*np.sign(q)*om*np.fft.fft(u)))   # leftward-moving
    return u,v
def verlet(force,u,v,mass,nsteps):
    u=u.copy(); v=v.copy(); a=force(u)/mass
    for _ in range(nsteps):
        v+=0.5*dt*a; u+=dt*v; a=force(u)/mass; v+=0.5*dt*a
    return u
def analytic(U):
    F=np.fft.fft(U); q=np.fft.fftfreq(len(U)); F[q<0]=0; F[q>0]*=2; return np.fft.ifft(F)
rows=[]
Ss={kd:S_of(Nc,kd) for kd in ('base','cut','mirror')}
Ss['per']=S_of(Nc,'per'); Ss['per_base']=S_of(Nc,'per_base')
for Xk in KLIST:
    k=Xk/3; vg=np.cos(k/2); om=2*np.sin(k/2)
    t_end=2*x0/vg; ns=int(round(t_end/dt))
    u,v=packet(k)
    Ua_free=cm(verlet(fat_free,u,v,1.0,ns)); Ua_per=cm(verlet(fat_per,u,v,1.0,ns))
    U0,V0=cm(u),cm(v)
    res={}; UMs={}
    for kd in ('base','cut','mirror','per_base','per'):
        S=Ss[kd]; UM=verlet(lambda x: -S@x, U0,V0,3.0,ns); UMs[kd]=UM
        ref=Ua_per if kd.startswith('per') else Ua_free
        err=np.linalg.norm(UM-ref)/np.linalg.norm(ref)
        Za,Zm=analytic(ref),analytic(UM)
        phi=np.angle(np.vdot(Zm,Za))            # Za ~ Zm*exp(i phi)
        if not kd.startswith('per'): phi=-phi   # reflected packet moves right: flip so phi>0 always means M's phase leads
        dsgn=1 if not kd.startswith('per') else -1
        jc=np.arange(Nc)
        cen=lambda Z: np.sum(jc*abs(Z)**2)/np.sum(abs(Z)**2)
        amp=np.linalg.norm(UM)/np.linalg.norm(ref)
        res[kd]=(err,phi,dsgn*(cen(Zm)-cen(Za)),amp)
    dw=(np.sqrt(g(w(Xk))/9)-om)
    print(f"   predicted from fit: (omega_M-omega_at)*t = {dw*t_end:+.4f} rad")
    print(f"   pure end effect of cut: ||U_cut-U_mirror||/||U_mirror|| = {np.linalg.norm(UMs['cut']-UMs['mirror'])/np.linalg.norm(UMs['mirror']):.3e}")
    # leftover energy check: reflected packet centred where? 
    print(f"kh={Xk}: t={t_end:.1f}, atoms cell-mean packet centroid (cells) free={np.sum(np.arange(Nc)*abs(analytic(Ua_free))**2)/np.sum(abs(analytic(Ua_free))**2):.1f}")
    for kd,(e,p,dc,amp) in res.items():
        print(f"   {kd:9s} relL2={e:.3e}  phase(atoms-M)={p:+.4f} rad  (M time lead {p/om:+.3f})  centroid shift along travel, M-atoms={dc:+.4f} cells  amp ratio={amp:.5f}")
    rows.append((Xk,res))
    sys.stdout.flush()
print("\nTABLE relative L2 error of cell-mean field after reflection (no-end: periodic, same travel time)")
print(" kh   | no corr  | cut      | mirror   | no-end(corr) | no-end(base)")
for Xk,res in rows:
    print(f" {Xk:4.2f} | {res['base'][0]:.2e} | {res['cut'][0]:.2e} | {res['mirror'][0]:.2e} | {res['per'][0]:.2e}     | {res['per_base'][0]:.2e}")
print("\nphase lead of M (rad); end-induced = end run minus no-end run")
for Xk,res in rows:
    print(f" {Xk:4.2f} | cut {res['cut'][1]-res['per'][1]:+.4f} | mirror {res['mirror'][1]-res['per'][1]:+.2e} | base {res['base'][1]-res['per_base'][1]:+.2e}")
