"""sweep: vibration modes of an aircraft under every external-store loading.

Karpel's fictitious-mass coupling method (M. Karpel, "Efficient Vibration Mode
Analysis of Aircraft with Multiple External Store Configurations", J. Aircraft
25(8), 1988) computes the basic aircraft's low modes once, with fictitious
masses at the store stations, and obtains any loading's modes from a small
coupling eigenproblem (the paper's Eq. 18).
"""

__version__ = "0.1.0"
