# Starting points for fcu-tune --robust on the paper plants' pitch axis (--also-from), where the
# starts of the --all run (the printed and the tuned gains) meet the envelope on no corner:
#   PD pitch:    Kp 70, Kd 7 (a grid of Kp x Kd on the nominal plant and the 4 corners at 0.05).
#   P-LQR pitch: the robust PD-LQR pitch gains as P-LQR: the same Kp, and the Q whose LQR gain is
#                PD-LQR's inner K plus Kd C A (the derivative of y = C x is C A x on this
#                relative-degree-2 plant, so Kd on it is a state feedback).
#   LQR pitch:   Q = (1e4, 1e8, 1e10) (a grid of log10 Q on the nominal plant and the 4 corners; the
#                last weight at its bound: it sets the DC loop gain that precision needs).
# Every other entry is that of gains_robust_paper.yaml after its --all run.
name: robust_starts
plant: paper
prefilter: true
laws:
  PID:
    roll:
      Kd: 1.971817904466896
      Ki: 7.502679847663228
      Kp: 29.64839529699248
      deriv_filter_radps: 300.0
    pitch:
      Kd: 1.9739846655185609
      Ki: 10.4862034245823
      Kp: 22.84178799483052
      deriv_filter_radps: 300.0
    yaw:
      Kd: 3.6449055619064783
      Ki: 2.220446049250313e-16
      Kp: 150.0
      deriv_filter_radps: 250.0
    z:
      Kd: 12.055679145129048
      Ki: 1.0314559893785692e-17
      Kp: 98.97725482549627
      deriv_filter_radps: 55.0
  PD:
    roll:
      Kd: 3.5002671035307418
      Kp: 65.68053216648832
      deriv_filter_radps: 1000.0
    pitch:
      Kd: 7.0
      Kp: 70.0
      deriv_filter_radps: 1000.0
    yaw:
      Kd: 3.710610594954378
      Kp: 149.99999660717816
      deriv_filter_radps: 300.0
    z:
      Kd: 12.605779111316592
      Kp: 105.5479418537655
      deriv_filter_radps: 60.0
  LQR:
    roll:
      Q_diag:
      - 0.0013953462860981708
      - 75714601.98802602
      - 10000000000.0
      R: 1.0
    pitch:
      Q_diag:
      - 10000.0
      - 100000000.0
      - 10000000000.0
      R: 1.0
    yaw:
      Q_diag:
      - 1548439.4916911055
      - 1293407240.2983863
      R: 1.0
    z:
      Q_diag:
      - 458.35870607604346
      - 71628.70393988476
      R: 1.0
  P-LQR:
    roll:
      Kp: 29.745547943115806
      Q_diag:
      - 19142.93119973422
      - 74098135.73166983
      - 3.1039918773908983
      R: 1.0
    pitch:
      Kp: 76.7116347985618
      Q_diag:
      - 518140.305
      - 1893067210.0
      - 0.915712202
      R: 1.0
    yaw:
      Kp: 18.827794690992047
      Q_diag:
      - 1551145.452031454
      - 1153513621.7493174
      R: 1.0
    z:
      Kp: 0.2388514188357107
      Q_diag:
      - 459.1374183165348
      - 71420.3042233751
      R: 1.0
  PD-LQR:
    roll:
      Kd: 3.525950722752689
      Kp: 63.09308184840971
      Q_diag:
      - 17.061853940163882
      - 32.16097164982011
      - 0.9220176836516852
      R: 1.0
      deriv_filter_radps: 1000.0
    pitch:
      Kd: 9.610646551381098
      Kp: 76.7116347985618
      Q_diag:
      - 43938.817262235854
      - 9.331885786088407
      - 0.9157159200744015
      R: 1.0
      deriv_filter_radps: 1000.0
    yaw:
      Kd: 5.705364186080484
      Kp: 22.622272077256433
      Q_diag:
      - 3.444254846245355
      - 505300340.0535144
      R: 1.0
      deriv_filter_radps: 1000.0
    z:
      Kd: 0.19985568813136997
      Kp: 0.8227791576721994
      Q_diag:
      - 439.9080585755838
      - 70851.19591650128
      R: 1.0
      deriv_filter_radps: 1000.0
  PD2-LQR:
    roll:
      Kd1: 6.131646764235403
      Kd2: -0.0020330399650998632
      Kp: 37.734947263255975
      Q_diag:
      - 0.02278020733208502
      - 123.24880358561605
      - 0.9185272023027362
      R: 1.0
      deriv_filter_radps: 1000.0
    pitch:
      Kd1: 5.432558398499543
      Kd2: 0.036143713244388
      Kp: 150.0
      Q_diag:
      - 1.3667417599166392
      - 33.61580952847423
      - 0.9219591946957159
      R: 1.0
      deriv_filter_radps: 1000.0
    yaw:
      Kd1: 0.3350648131707341
      Kd2: -0.018934395081457563
      Kp: 23.29624709601787
      Q_diag:
      - 8.279719582485344
      - 2843305.5280495402
      R: 1.0
      deriv_filter_radps: 1000.0
    z:
      Kd1: 0.0477716558565712
      Kd2: 0.17898564848471943
      Kp: -1.7897471082691025
      Q_diag:
      - 718.8806812477076
      - 106695.971000098
      R: 1.0
      deriv_filter_radps: 1000.0
