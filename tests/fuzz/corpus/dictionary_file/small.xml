<?xml version="1.0"?>
<opencv_storage>
<nmarkers>2</nmarkers>
<markersize>4</markersize>
<maxCorrectionBits>1</maxCorrectionBits>
<marker_0>"1011001011100001"</marker_0>
<marker_1>"0110110000111010"</marker_1>
</opencv_storage>
