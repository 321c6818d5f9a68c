"""The camera's side: frame sources, registration of the camera to a phantom, the tip tracker, and
photo-like synthetic frames (the virtual robot's camera and the tracker's test bed).

    source.py        VideoCapture (index or video file), image folder, a robot's frame stream
    registration.py  camera -> phantom homography (marked points, or ORB + RANSAC + ECC), registration.yaml
    tracker.py       TipTracker: wire segmentation, tip, wire polyline, folded, loss, deadband
    synthetic.py     SyntheticCamera: the phantom photo with the wire, catheter, glare, blur and noise
"""
