<?xml version="1.0"?>
<opencv_storage>
<adaptiveThreshWinSizeMin>5</adaptiveThreshWinSizeMin>
<adaptiveThreshConstant>6.5000000000000000e+00</adaptiveThreshConstant>
<detectInvertedMarker>1</detectInvertedMarker>
<minMarkerLengthRatioOriginalImg>2.0000000000000000e-02</minMarkerLengthRatioOriginalImg>
</opencv_storage>
