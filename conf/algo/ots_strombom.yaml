# OTS with Strombom et al.'s (2014) collecting point behind the farthest sheep (ours).
name: ots_strombom
alpha: 0.0
