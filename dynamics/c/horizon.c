/* hydrogrip: the closed loop over n samples around the sample function ${fn}
   (x, xc, ref, w, w_prev, p) -> (x_next, xc_next, log, u, y), state carried from sample to sample (HorizonLoop).
   Appended to the CasADi-generated C of ${fn}; casadi_int and casadi_real are that file's typedefs. */
int hydrogrip_horizon(const casadi_real* x0, const casadi_real* xc0, const casadi_real* R, const casadi_real* W,
                      const casadi_real* WP, const casadi_real* P, casadi_real* X, casadi_real* XC, casadi_real* LOG,
                      casadi_real* U, casadi_real* Y, casadi_int n, casadi_int* iw, casadi_real* w) {
  const casadi_real* arg[${sz_arg}];
  casadi_real* res[${sz_res}];
  const casadi_real* x = x0;
  const casadi_real* xc = xc0;
  casadi_int k;
  for (k = 0; k < n; ++k) {
    arg[0] = x; arg[1] = xc; arg[2] = R + k * ${nref}; arg[3] = W + k * ${nw}; arg[4] = WP + k * ${nw}; arg[5] = P;
    res[0] = X + k * ${nx}; res[1] = XC + k * ${nxc}; res[2] = LOG + k * ${nlog}; res[3] = U + k * ${nu};
    res[4] = Y + k * ${ny};
    if (${fn}(arg, res, iw, w, 0)) return 1;
    x = res[0]; xc = res[1];
  }
  return 0;
}
