/* hydrogrip: ${fn}(x, u, p) -> y over n rows of X [n x ${nx}] and U [n x ${nu}] with one p (ColumnMap).
   Appended to the CasADi-generated C of ${fn}; casadi_int and casadi_real are that file's typedefs. */
int hydrogrip_columns(const casadi_real* X, const casadi_real* U, const casadi_real* P, casadi_real* Y,
                      casadi_int n, casadi_int* iw, casadi_real* w) {
  const casadi_real* arg[${sz_arg}];
  casadi_real* res[${sz_res}];
  casadi_int k;
  for (k = 0; k < n; ++k) {
    arg[0] = X + k * ${nx}; arg[1] = U + k * ${nu}; arg[2] = P; res[0] = Y + k * ${ny};
    if (${fn}(arg, res, iw, w, 0)) return 1;
  }
  return 0;
}
